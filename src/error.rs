//! The crate's error type: every rejected input and every failed device call says what and why.
//!
//! One variant per kind of mistake: a bad value ([`Error::InvalidInput`], a bad workgroup size
//! included, wherever it is given), a malformed batch or binding ([`Error::Batch`]), no finite
//! answer ([`Error::OutOfDomain`]), and for the device: none usable ([`Error::NoDevice`]), out
//! of memory ([`Error::OutOfMemory`]), lost ([`Error::DeviceLost`]), not finished in time
//! ([`Error::Timeout`]), any other failed call (`Error::Vulkan`, feature `gpu`), and host
//! access to memory that cannot be mapped ([`Error::Memory`]); a fitted light that broke its
//! stated limits is [`Error::Fit`], other derived data that did (a prepared material, a warped
//! lobe) [`Error::Invariant`].

/// Errors of the `asg` library.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input value is out of its domain (NaN, negative bandwidth, non-unit vector, a
    /// workgroup size beyond the device's limits, ...).
    #[error("invalid {what}: {why}")]
    InvalidInput {
        /// Which input (e.g. "frame", "lambda", "workgroup_size").
        what: &'static str,
        /// Why it was rejected, with the offending value.
        why: String,
    },
    /// A method was asked for a result outside the range where its formula is finite.
    #[error("{method}: {why}")]
    OutOfDomain {
        /// The operator and method (e.g. "integral/simple").
        method: &'static str,
        /// Why no finite answer exists.
        why: String,
    },
    /// No Vulkan loader or no usable device.
    #[error("no Vulkan device: {0}")]
    NoDevice(String),
    /// A Vulkan call failed (other than running out of memory, losing the device or a fence
    /// wait timing out).
    ///
    /// ```
    /// use asg::gpu::ash::vk;
    /// let e = asg::Error::from_vk("vkCreateBuffer", vk::Result::ERROR_INITIALIZATION_FAILED);
    /// assert!(matches!(e, asg::Error::Vulkan { result: vk::Result::ERROR_INITIALIZATION_FAILED, .. }));
    /// assert_eq!(e.to_string(), "Vulkan call vkCreateBuffer failed: ERROR_INITIALIZATION_FAILED");
    /// ```
    #[cfg(feature = "gpu")]
    #[error("Vulkan call {call} failed: {result:?}")]
    Vulkan {
        /// The failing entry point.
        call: &'static str,
        /// The `VkResult` it returned.
        result: ash::vk::Result,
    },
    /// The device did not finish a submission within the fence timeout
    /// ([`crate::gpu::ContextOptions::fence_timeout`]): a kernel that runs too long, or a device
    /// that stopped answering without reporting it lost.
    ///
    /// The work may still run; the library keeps its command buffer and every buffer and
    /// descriptor set it may use until it finishes (they count in
    /// [`crate::gpu::Device::usage`]). The context stays usable: each later call first waits
    /// (up to the fence timeout again) for that work, then runs as usual, or fails with this
    /// error while the work still runs. If the device never finishes, drop the context: it
    /// then leaks its Vulkan objects (logged) rather than destroy what the device may use.
    #[error(
        "timed out after {waited:?} waiting for the device to finish {what}; the work keeps \
         running and the context is usable once it ends (raise ContextOptions::fence_timeout \
         for longer work; drop the context if the device never finishes)"
    )]
    Timeout {
        /// What was running: the kernel and the elements of the submission.
        what: String,
        /// How long the call waited.
        waited: std::time::Duration,
    },
    /// Device or host memory ran out (`VK_ERROR_OUT_OF_DEVICE_MEMORY`,
    /// `VK_ERROR_OUT_OF_HOST_MEMORY`, the allocator's out-of-memory, or the context's memory
    /// budget). Nothing was left allocated: the context stays usable, e.g. for a smaller batch.
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    /// The device was lost (`VK_ERROR_DEVICE_LOST`: a driver crash, a GPU reset, a kernel that
    /// ran too long). The context cannot be used any more: drop it and create a new one.
    #[error("device lost: {0}")]
    DeviceLost(String),
    /// Host access to device memory failed (a buffer that is not host-visible was mapped, or
    /// the allocator could not be created).
    #[error("device memory: {0}")]
    Memory(String),
    /// A batch was malformed (empty, mismatched lengths, too large for a binding or a dispatch).
    #[error("bad batch: {0}")]
    Batch(String),
    /// A value derived from valid inputs broke its stated limits: a prepared material's NDF
    /// lobes (`render::material::Prepared::check`) or a warped lobe
    /// ([`crate::math::warp::warp`]) — a non-finite value, a bandwidth above the
    /// maximum, an energy off by more than the stated factor. Nothing is computed from it.
    ///
    /// ```
    /// use asg::{math::warp::{warp, WarpMethod}, Asg, Frame, Vec3};
    /// // An NDF lobe at the largest bandwidth seen almost edge-on: its warp would be sharper
    /// // than any lobe may be.
    /// let ndf = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 1e150, 1e150, 1.0)?;
    /// let o = Vec3::new(1.0, 0.0, 1e-6).normalize();
    /// let e = warp(&ndf, o, WarpMethod::Full).unwrap_err();
    /// assert!(matches!(e, asg::Error::Invariant { what: "warped lobe", .. }), "{e}");
    /// # Ok::<(), asg::Error>(())
    /// ```
    #[error("{what} from {input} broke its limits: {why}")]
    Invariant {
        /// What was derived (e.g. "warped lobe", "prepared material").
        what: &'static str,
        /// The input it was derived from, with its values.
        input: String,
        /// Which limit was broken, with the values.
        why: String,
    },
    /// A fitted light broke its stated limits (a non-finite or out-of-range lobe, an energy off
    /// the map's by more than the stated tolerance, an error above the fit it started from).
    /// Nothing is rendered from it.
    #[error("the fit of {lobes} lobes to {map} failed its check: {why}")]
    Fit {
        /// The environment map (its file, or its size where it has none).
        map: String,
        /// The lobe count asked for.
        lobes: usize,
        /// Which limit was broken, with the values.
        why: String,
    },
}

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::InvalidInput`].
    pub fn invalid(what: &'static str, why: impl Into<String>) -> Self {
        Error::InvalidInput {
            what,
            why: why.into(),
        }
    }

    /// `Ok` where two counts that must agree do, else [`Error::InvalidInput`] for `what` saying
    /// "`got` `items` for `want` `of`" (e.g. `3 alpha values for 4 pixels`). Used by the
    /// shading application's images and kernels.
    #[cfg(feature = "render")]
    pub(crate) fn check_count(
        what: &'static str,
        got: usize,
        items: &str,
        want: usize,
        of: &str,
    ) -> Result<()> {
        if got == want {
            Ok(())
        } else {
            Err(Error::invalid(
                what,
                format!("{got} {items} for {want} {of}"),
            ))
        }
    }

    /// The error of a failed Vulkan call `call`: out-of-memory results become
    /// [`Error::OutOfMemory`], `VK_ERROR_DEVICE_LOST` [`Error::DeviceLost`], with what to do;
    /// anything else [`Error::Vulkan`].
    #[cfg(feature = "gpu")]
    pub fn from_vk(call: &'static str, result: ash::vk::Result) -> Self {
        use ash::vk::Result as R;
        match result {
            R::ERROR_OUT_OF_DEVICE_MEMORY | R::ERROR_OUT_OF_HOST_MEMORY => {
                Error::OutOfMemory(format!(
                    "{call} returned {result:?}; use smaller batches or images, free buffers, \
                     or a device with more memory (the context stays usable)"
                ))
            }
            R::ERROR_DEVICE_LOST => Error::DeviceLost(format!(
                "{call} returned {result:?} (a driver crash, a GPU reset or a kernel that ran \
                 too long); drop the context and create a new one"
            )),
            _ => Error::Vulkan { call, result },
        }
    }
}

/// Maps a failed Vulkan call to its [`Error`] ([`Error::from_vk`]), for `map_err`.
#[cfg(feature = "gpu")]
pub(crate) fn vk_error(call: &'static str) -> impl Fn(ash::vk::Result) -> Error {
    move |r| Error::from_vk(call, r)
}

#[cfg(all(test, feature = "render"))]
mod tests {
    use super::Error;

    #[test]
    fn check_count_names_both_counts() {
        assert!(Error::check_count("image", 4, "alpha values", 4, "pixels").is_ok());
        let e = Error::check_count("image", 3, "alpha values", 4, "pixels").unwrap_err();
        assert!(
            matches!(e, Error::InvalidInput { what: "image", .. }),
            "{e:?}"
        );
        assert_eq!(e.to_string(), "invalid image: 3 alpha values for 4 pixels");
    }
}
