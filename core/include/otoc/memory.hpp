// Allocator settings for a program that runs many solves, one after another
// or on several threads: the CLI's sweeps and benchmarks, the server's workers.
#pragma once

namespace otoc {

// Keeps up to 64 MB of freed memory per glibc malloc arena for the next solve
// and maps only blocks over 32 MB directly. A solve allocates its passes'
// buffers afresh, and glibc's default trimming handed them back to the kernel
// after a solve, which zeroed and faulted them in again for the next: a
// 1,000-point sweep of short fig4a points spent 0.65 s of its 4.1 s in the
// kernel (otoc sweep --threads 1), 0.04 s of 3.0 s with these; the server's
// page faults per fig4a job fell from 100-340 to 10. A large solve's blocks
// still go back to the kernel when it ends. Call it once, before any thread
// starts.
void keep_freed_memory();

}  // namespace otoc
