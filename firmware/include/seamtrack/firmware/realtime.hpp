// Real-time set-up of the calling thread and the process: SCHED_FIFO
// priority, CPU affinity, locked memory. Each call returns true or false
// with the reason in *error (errno text); the caller's RealtimePolicy decides
// whether a failure is fatal or a warning (libfranka's kEnforce / kIgnore).
// Call at start-up, never on the frame path. Thread safe.
#pragma once

#include <string>

namespace seamtrack::firmware {

enum class RealtimePolicy { kOff, kWarn, kFatal };

// SCHED_FIFO at `priority` (1..99) for the calling thread.
bool set_thread_fifo(int priority, std::string* error);
// Pins the calling thread to one CPU (< 0: leave it).
bool set_thread_cpu(int cpu, std::string* error);
// mlockall(MCL_CURRENT | MCL_FUTURE).
bool lock_all_memory(std::string* error);
// Names the calling thread (for top -H, ps; at most 15 characters).
void set_thread_name(const char* name);

}  // namespace seamtrack::firmware
