//! Output stores for large results.
//!
//! Evaluation at low degree is bound by the bandwidth of writing the output. When the output
//! is far larger than the caches, ordinary stores first read every cache line they write
//! (read-for-ownership), halving the useful bandwidth. Non-temporal ("streaming") stores
//! write whole lines without reading them. They are used only when the call's output exceeds
//! [`STREAM_BYTES`]; below it the output is likely to be read again from cache.
//! The values stored are the same bits either way.

/// Output size (bytes) from which a call streams its stores.
pub(crate) const STREAM_BYTES: usize = 16 << 20;

/// Copy `src` to `dst` (same length) with streaming stores where the target allows.
#[inline(always)]
pub(crate) fn copy<C: Copy + 'static>(dst: &mut [C], src: &[C]) {
    debug_assert_eq!(dst.len(), src.len());
    #[cfg(target_arch = "x86_64")]
    {
        let size = std::mem::size_of::<C>();
        if size == 8 || size == 4 {
            // SAFETY: SSE2 is part of x86_64. Pointers stay within the two slices (same
            // length); the streaming store needs 16-byte alignment, reached by the scalar head.
            unsafe {
                use std::arch::x86_64::{_mm_loadu_si128, _mm_stream_si128, __m128i};
                let n_bytes = std::mem::size_of_val(dst);
                let d = dst.as_mut_ptr() as *mut u8;
                let s = src.as_ptr() as *const u8;
                let mut i = 0usize;
                while i < n_bytes && (d.add(i) as usize) % 16 != 0 {
                    std::ptr::copy_nonoverlapping(s.add(i), d.add(i), size);
                    i += size;
                }
                while i + 16 <= n_bytes {
                    _mm_stream_si128(d.add(i) as *mut __m128i, _mm_loadu_si128(s.add(i) as *const __m128i));
                    i += 16;
                }
                while i < n_bytes {
                    std::ptr::copy_nonoverlapping(s.add(i), d.add(i), size);
                    i += size;
                }
            }
            return;
        }
    }
    dst.copy_from_slice(src);
}

/// Make streaming stores visible to other threads (call once after the last [`copy`]).
#[inline(always)]
pub(crate) fn fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86_64.
    unsafe {
        std::arch::x86_64::_mm_sfence();
    }
}
