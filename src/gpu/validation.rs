//! Validation: what an instance enables for it ([`ValidationSetup`]), and the layer's messages,
//! collected in a [`ValidationLog`] and passed to the `log` crate (errors as `log::error!`, the
//! rest as `log::warn!`, target `asg::vulkan`). An owned context uses both; a host engine may
//! use them for its own instance.

use std::ffi::{c_char, c_void, CStr};
use std::sync::{Arc, Mutex, MutexGuard};

use ash::vk;

use crate::error::{vk_error, Error, Result};

/// The Khronos validation layer.
pub const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Synchronization validation (also checks the barriers), where the layer offers it.
const ENABLES: [vk::ValidationFeatureEnableEXT; 1] =
    [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];

/// The instance layers and extensions validation needs: [`VALIDATION_LAYER`],
/// `VK_EXT_debug_utils` (for [`ValidationLog::messenger_info`]), and `VK_EXT_validation_features`
/// where the layer offers it (then chain [`ValidationSetup::features`] into
/// `VkInstanceCreateInfo` for synchronization validation). The default enables nothing.
#[derive(Clone, Debug, Default)]
pub struct ValidationSetup {
    /// Layer names for `VkInstanceCreateInfo::ppEnabledLayerNames` (static strings).
    pub layers: Vec<*const c_char>,
    /// Extension names for `ppEnabledExtensionNames` (static strings).
    pub extensions: Vec<*const c_char>,
    /// Whether synchronization validation is available (`VK_EXT_validation_features`).
    pub synchronization: bool,
}

impl ValidationSetup {
    /// What `entry`'s loader offers for validation.
    ///
    /// Errors: [`Error::NoDevice`] saying what to install when the layer is missing.
    pub fn query(entry: &ash::Entry) -> Result<Self> {
        // SAFETY: plain enumeration calls on a loaded entry.
        let available = unsafe { entry.enumerate_instance_layer_properties() }
            .map_err(vk_error("vkEnumerateInstanceLayerProperties"))?;
        if !available
            .iter()
            .any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER))
        {
            return Err(Error::NoDevice(
                "validation was requested (ContextOptions::validation) but \
                 VK_LAYER_KHRONOS_validation is not installed; install it with \
                 `apt-get install vulkan-validationlayers`"
                    .into(),
            ));
        }
        // SAFETY: as above, for the layer's own extensions.
        let layer_ext =
            unsafe { entry.enumerate_instance_extension_properties(Some(VALIDATION_LAYER)) }
                .unwrap_or_default();
        let synchronization = layer_ext
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(ash::ext::validation_features::NAME));
        let mut extensions = vec![ash::ext::debug_utils::NAME.as_ptr()];
        if synchronization {
            extensions.push(ash::ext::validation_features::NAME.as_ptr());
        }
        Ok(Self {
            layers: vec![VALIDATION_LAYER.as_ptr()],
            extensions,
            synchronization,
        })
    }

    /// The `VkValidationFeaturesEXT` that turns synchronization validation on (chain it only
    /// when [`ValidationSetup::synchronization`]).
    pub fn features(&self) -> vk::ValidationFeaturesEXT<'static> {
        vk::ValidationFeaturesEXT::default().enabled_validation_features(&ENABLES)
    }
}

/// The messages the validation layer (and loader) reported, warnings and errors, in order.
/// Cheap to clone; clones share the log, so it can be read after the context is gone
/// (messages from device and instance destruction included).
#[derive(Clone, Debug, Default)]
pub struct ValidationLog(Arc<Mutex<Vec<String>>>);

impl ValidationLog {
    /// A copy of every message so far.
    pub fn messages(&self) -> Vec<String> {
        self.lock().clone()
    }
    /// Removes and returns every message so far.
    pub fn take(&self) -> Vec<String> {
        std::mem::take(&mut *self.lock())
    }
    /// True when nothing was reported.
    pub fn is_empty(&self) -> bool {
        self.lock().is_empty()
    }
    fn lock(&self) -> MutexGuard<'_, Vec<String>> {
        // A poisoned log still holds valid strings.
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A messenger create info (warnings and errors, general, validation and performance) that
    /// feeds this log and the `log` crate. The log (or a clone) must outlive the messenger, and
    /// the instance when chained into `vkCreateInstance`.
    pub fn messenger_info(&self) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
        vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                    | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(debug_callback))
            .user_data(Arc::as_ptr(&self.0) as *mut c_void)
    }
}

/// Receives every validation message; `user` is the `Mutex<Vec<String>>` inside a
/// [`ValidationLog`] that outlives the messenger (and the instance).
unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the layer passes a valid callback-data pointer (or null) for the call's duration,
    // and its strings are NUL-terminated or null, which `*_as_c_str` handle.
    let (id, text) = unsafe {
        match data.as_ref() {
            Some(d) => (
                d.message_id_name_as_c_str()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                d.message_as_c_str()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            ),
            None => (String::new(), String::new()),
        }
    };
    let line = format!("[{severity:?} {types:?}] {id}: {text}");
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        log::error!(target: "asg::vulkan", "{line}");
    } else {
        log::warn!(target: "asg::vulkan", "{line}");
    }
    // SAFETY: `user` is `Arc::as_ptr` of the log's mutex, kept alive by the device (and the
    // instance-creation chain) until after the messenger and the instance are destroyed.
    if let Some(log) = unsafe { (user as *const Mutex<Vec<String>>).as_ref() } {
        log.lock().unwrap_or_else(|p| p.into_inner()).push(line);
    }
    vk::FALSE
}
