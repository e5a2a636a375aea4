#!/usr/bin/env bash
# Installs the system packages the build and the GPU tests need, only those missing:
#   mesa-vulkan-drivers      lavapipe, Mesa's CPU Vulkan device (the test device)
#   libvulkan1               the Vulkan loader (libvulkan.so.1, loaded at run time)
#   libshaderc-dev           shaderc's static archive (build.rs compiles glsl/ with it; see
#   glslang-dev spirv-tools  .cargo/config.toml) and the glslang / SPIRV-Tools archives it links
#   vulkan-validationlayers  VK_LAYER_KHRONOS_validation (tests run with validation on)
#   vulkan-tools             vulkaninfo (shows the device in the CI log)
# Runs `apt-get update` only if something is missing. Needs root (or sudo) to install.
set -euo pipefail

packages=(mesa-vulkan-drivers libvulkan1 libshaderc-dev glslang-dev spirv-tools
          vulkan-validationlayers vulkan-tools)

missing=()
for p in "${packages[@]}"; do
    if dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        echo "setup: $p is installed"
    else
        missing+=("$p")
    fi
done

if [ "${#missing[@]}" -eq 0 ]; then
    echo "setup: nothing to install"
    exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "setup: missing ${missing[*]}, and there is no apt-get; install them by hand" >&2
    exit 1
fi

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        sudo_cmd=(sudo)
    else
        echo "setup: missing ${missing[*]}; run as root (or install sudo)" >&2
        exit 1
    fi
fi

export DEBIAN_FRONTEND=noninteractive
echo "setup: installing ${missing[*]}"
echo "setup: + apt-get update"
"${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update
echo "setup: + apt-get install -y --no-install-recommends ${missing[*]}"
"${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive \
    apt-get install -y --no-install-recommends "${missing[@]}"
