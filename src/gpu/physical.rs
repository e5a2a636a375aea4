//! The physical device: which one is picked ([`pick_physical_device`]) and what the library
//! needs to know about it ([`DeviceInfo`]: limits, memory, timestamps), including the one check
//! of a workgroup size against those limits.

use ash::vk;

use super::options::INSTALL_HINT;
use crate::error::{vk_error, Error, Result};

/// What the kernels and their callers need to know about the chosen device.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceInfo {
    /// `VkPhysicalDeviceProperties::deviceName` (lavapipe: `llvmpipe (LLVM …)`).
    pub name: String,
    /// Discrete, integrated, virtual or CPU.
    pub device_type: vk::PhysicalDeviceType,
    /// The device's Vulkan version (`vk::api_version_major(..)` etc. decode it).
    pub api_version: u32,
    /// Largest range one storage-buffer descriptor may cover, in bytes (lavapipe: 128 MiB).
    pub max_storage_buffer_range: u32,
    /// Required alignment of storage-buffer descriptor offsets, in bytes.
    pub min_storage_buffer_offset_alignment: u64,
    /// Most texels one texel-buffer view may cover (lavapipe: 2^27; at least 65536).
    pub max_texel_buffer_elements: u32,
    /// Required alignment of texel-buffer view offsets, in bytes.
    pub min_texel_buffer_offset_alignment: u64,
    /// Largest workgroup count per dispatch, per dimension.
    pub max_compute_work_group_count: [u32; 3],
    /// Largest workgroup size (invocations).
    pub max_compute_work_group_invocations: u32,
    /// Largest workgroup size per dimension.
    pub max_compute_work_group_size: [u32; 3],
    /// Push-constant space, in bytes (at least 128).
    pub max_push_constants_size: u32,
    /// The default subgroup size (lavapipe: 8 on AVX2 hosts).
    pub subgroup_size: u32,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    /// Valid bits of timestamps on the compute queue (0: no timestamps).
    pub timestamp_valid_bits: u32,
    /// The property flags of each memory type, in index order.
    pub memory_types: Vec<vk::MemoryPropertyFlags>,
    /// The size of each memory heap, in bytes.
    pub memory_heaps: Vec<u64>,
}

impl DeviceInfo {
    /// True for a CPU device (lavapipe).
    pub fn is_cpu(&self) -> bool {
        self.device_type == vk::PhysicalDeviceType::CPU
    }
    /// The device's Vulkan version as `major.minor.patch`.
    pub fn api_version_string(&self) -> String {
        let v = self.api_version;
        format!(
            "{}.{}.{}",
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v)
        )
    }

    /// Checks a workgroup size (invocations along x) against the device's limits.
    ///
    /// Errors: [`Error::InvalidInput`] (`what = "workgroup_size"`) when it is 0 or above
    /// `maxComputeWorkGroupInvocations` / `maxComputeWorkGroupSize[0]`; `source` says where the
    /// size came from.
    pub(crate) fn check_workgroup_size(&self, wg: u32, source: &str) -> Result<u32> {
        let max = self.max_compute_work_group_size[0].min(self.max_compute_work_group_invocations);
        if wg == 0 || wg > max {
            return Err(Error::InvalidInput {
                what: "workgroup_size",
                why: format!(
                    "{wg} outside 1..={max} (maxComputeWorkGroupInvocations / \
                     maxComputeWorkGroupSize[0] of {}); {source}",
                    self.name
                ),
            });
        }
        Ok(wg)
    }
}

fn is_lavapipe_alias(wanted: &str) -> bool {
    matches!(wanted, "lavapipe" | "llvmpipe" | "cpu")
}

fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 4,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 3,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 1,
        _ => 0,
    }
}

/// Picks the physical device and its first compute-capable queue family.
pub(crate) fn pick_physical_device(
    instance: &ash::Instance,
    wanted: Option<&str>,
) -> Result<(vk::PhysicalDevice, u32)> {
    // SAFETY: plain enumeration on a valid instance.
    let devices = unsafe { instance.enumerate_physical_devices() }
        .map_err(vk_error("vkEnumeratePhysicalDevices"))?;
    let mut seen = Vec::new();
    let mut best: Option<(u32, vk::PhysicalDevice, u32)> = None;
    let wanted = wanted.map(|w| w.trim().to_lowercase());
    for pd in devices {
        // SAFETY: `pd` was enumerated from this instance.
        let props = unsafe { instance.get_physical_device_properties(pd) };
        let name = props
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        // SAFETY: as above.
        let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
        let family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.queue_count > 0);
        let api_ok = props.api_version >= vk::API_VERSION_1_1;
        seen.push(format!(
            "{name} ({:?}, Vulkan {}.{}{})",
            props.device_type,
            vk::api_version_major(props.api_version),
            vk::api_version_minor(props.api_version),
            if family.is_none() {
                ", no compute queue"
            } else {
                ""
            }
        ));
        let (Some(family), true) = (family, api_ok) else {
            continue;
        };
        if let Some(w) = &wanted {
            let hit = if is_lavapipe_alias(w) {
                props.device_type == vk::PhysicalDeviceType::CPU
                    || name.to_lowercase().contains("llvmpipe")
            } else {
                name.to_lowercase().contains(w.as_str())
            };
            if !hit {
                continue;
            }
        }
        let rank = type_rank(props.device_type);
        if best.is_none_or(|(r, _, _)| rank > r) {
            best = Some((rank, pd, family as u32));
        }
    }
    match best {
        Some((_, pd, family)) => Ok((pd, family)),
        None => {
            let found = if seen.is_empty() {
                "none".to_string()
            } else {
                seen.join("; ")
            };
            Err(Error::NoDevice(match wanted {
                Some(w) => format!(
                    "no Vulkan 1.1 compute device matches ContextOptions::device \
                     = {w:?} (devices found: {found}); for lavapipe {INSTALL_HINT}"
                ),
                None => format!(
                    "no Vulkan 1.1 device with a compute queue (devices found: {found}); \
                     {INSTALL_HINT}"
                ),
            }))
        }
    }
}

pub(crate) fn device_info(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    family: u32,
) -> DeviceInfo {
    let mut subgroup = vk::PhysicalDeviceSubgroupProperties::default();
    let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut subgroup);
    // SAFETY: Vulkan 1.1 core query on a device of this instance; the chain refers to locals.
    unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
    let props = props2.properties;
    // SAFETY: as above.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    // SAFETY: as above.
    let mem = unsafe { instance.get_physical_device_memory_properties(pd) };
    let limits = props.limits;
    DeviceInfo {
        name: props
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        device_type: props.device_type,
        api_version: props.api_version,
        max_storage_buffer_range: limits.max_storage_buffer_range,
        min_storage_buffer_offset_alignment: limits.min_storage_buffer_offset_alignment,
        max_texel_buffer_elements: limits.max_texel_buffer_elements,
        min_texel_buffer_offset_alignment: limits.min_texel_buffer_offset_alignment,
        max_compute_work_group_count: limits.max_compute_work_group_count,
        max_compute_work_group_invocations: limits.max_compute_work_group_invocations,
        max_compute_work_group_size: limits.max_compute_work_group_size,
        max_push_constants_size: limits.max_push_constants_size,
        subgroup_size: subgroup.subgroup_size,
        timestamp_period_ns: limits.timestamp_period,
        timestamp_valid_bits: if limits.timestamp_compute_and_graphics == vk::TRUE {
            families
                .get(family as usize)
                .map_or(0, |f| f.timestamp_valid_bits)
        } else {
            0
        },
        memory_types: mem
            .memory_types_as_slice()
            .iter()
            .map(|t| t.property_flags)
            .collect(),
        memory_heaps: mem.memory_heaps_as_slice().iter().map(|h| h.size).collect(),
    }
}
