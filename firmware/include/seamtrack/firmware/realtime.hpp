// Real-time set-up of the calling thread and the process: SCHED_FIFO
// priority, CPU affinity, locked memory. Each call returns true or false
// with the reason in *error (errno text); the caller's RealtimePolicy decides
// whether a failure is fatal or a warning (libfranka's kEnforce / kIgnore).
// Call at start-up, never on the frame path. Thread safe.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>

namespace seamtrack::firmware {

enum class RealtimePolicy { kOff, kWarn, kFatal };

// SCHED_FIFO at `priority` (1..99) for the calling thread.
bool set_thread_fifo(int priority, std::string* error);
// Pins the calling thread to one CPU (< 0: leave it).
bool set_thread_cpu(int cpu, std::string* error);
// mlockall(MCL_CURRENT | MCL_FUTURE).
bool lock_all_memory(std::string* error);
// Locks what the frame path touches, not everything mapped (mlockall would
// also lock every library the process loads, most never touched): every
// private writable anonymous mapping up to kMaxPrefaultBytes (the heap and
// the large allocations made so far: frame buffers, pipelines, tables), and
// the file mappings of the executable and of the libraries whose file name
// starts with one of `libraries` ("libc.so", "libopencv_core", ...). mlock
// faults them in now rather than on the frame path. Memory allocated later
// is not locked. Call once the buffers exist, before the threads start.
inline constexpr std::size_t kMaxPrefaultBytes = std::size_t{256} << 20;
bool lock_hot_memory(std::span<const std::string_view> libraries, std::string* error);
// Locks the calling thread's stack (call from the thread; with a bounded
// stack size, see kThreadStackBytes).
bool lock_thread_stack(std::string* error);
// Stack size of the daemon's threads: what they use is a few tens of KiB
// (no recursion, no large locals); a bound keeps a locked stack small.
inline constexpr std::size_t kThreadStackBytes = std::size_t{1} << 20;
// The process's locked (VmLck) and resident (VmRSS) memory, bytes; false
// when /proc/self/status cannot be read.
bool memory_usage(std::size_t* locked_bytes, std::size_t* resident_bytes);
// Names the calling thread (for top -H, ps; at most 15 characters).
void set_thread_name(const char* name);

}  // namespace seamtrack::firmware
