//! The validation layer's messages: collected in a [`ValidationLog`] and passed to the `log`
//! crate (errors as `log::error!`, the rest as `log::warn!`, target `asg::vulkan`).

use std::ffi::c_void;
use std::sync::{Arc, Mutex, MutexGuard};

use ash::vk;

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

    /// The messenger create info that feeds this log; the log must outlive the messenger (and
    /// the instance, when chained into `vkCreateInstance`).
    pub(crate) fn messenger_info(&self) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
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
