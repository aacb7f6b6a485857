//! The allocator setting a trainer runs with.
//!
//! Why: every update allocates and frees the same large buffers (the rollout's
//! observations, 32 MB for the SAVN network's 20 x 16 unroll; the packed acting weights;
//! activations of the training pass; a gradient per weight, 26 MB for the LSTM's input
//! weights). glibc's allocator maps a block of more than its mmap threshold (128 KB,
//! raised as such blocks are freed) straight from the kernel, gives it back when freed,
//! and trims the heap's free top, so the next update's buffers are fresh pages again,
//! each one a page fault on first touch: ~20,000 faults per update of the SAVN network,
//! ~15% of its time (`bench_train`; docs/performance.md, "Page faults"). With the
//! threshold at its largest (32 MiB) and trimming off, freed blocks stay in the heap and
//! are reused: ~25 faults per update.

use std::sync::Once;

/// The largest mmap threshold glibc accepts on 64-bit targets.
const MMAP_THRESHOLD: i32 = 32 * 1024 * 1024;

/// Serve allocations up to 32 MiB from the heap and keep freed memory there (glibc only;
/// elsewhere nothing). Once per process, for the whole process (every thread's arena):
/// it keeps its peak heap for its lifetime, also for what it does after training (an
/// evaluation in the same process), as a training process does anyway. Where glibc
/// refuses the setting (a `glibc.malloc.hugetlb` tunable lowers the largest threshold)
/// it says so in the log and the allocator stays as it was.
pub fn reuse_freed_blocks() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            // SAFETY: mallopt only changes the allocator's parameters, under its own lock;
            // blocks allocated before keep working either way.
            let ok = unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                    && libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX) == 1
            };
            if !ok {
                tracing::info!("glibc refused the allocator setting for training (mallopt)");
            }
        }
    });
}
