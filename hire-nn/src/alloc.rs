//! Allocator tuning for programs that make many large, short-lived tensors.

/// Ask the C allocator to keep freed memory for reuse (call once, at the start of a program).
///
/// Why: glibc serves blocks over its mmap threshold with fresh mappings and trims the heap top
/// when it is freed, so each minibatch's multi-megabyte tensors come back as new pages that the
/// kernel must fault in and zero (5-10% of a PPO update here). This raises the mmap threshold to
/// its 32 MiB maximum and the trim threshold to 1 GiB; the cost is that up to that much freed
/// memory stays with the process. A no-op off glibc.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[allow(unsafe_code)]
    {
        // glibc's <malloc.h>: int mallopt(int param, int value).
        unsafe extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        const M_TRIM_THRESHOLD: i32 = -1;
        const M_MMAP_THRESHOLD: i32 = -3;
        // SAFETY: mallopt only changes allocator tuning; both values are in glibc's valid ranges.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
        }
    }
}
