#include "seamtrack/firmware/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstring>

namespace seamtrack::firmware {

bool set_thread_fifo(int priority, std::string* error) {
  sched_param p{};
  p.sched_priority = priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p);
  if (rc != 0) {
    if (error != nullptr) {
      *error = "SCHED_FIFO priority " + std::to_string(priority) + ": " + std::strerror(rc) +
               " (needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least that)";
    }
    return false;
  }
  return true;
}

bool set_thread_cpu(int cpu, std::string* error) {
  if (cpu < 0) return true;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
  if (rc != 0) {
    if (error != nullptr) *error = "CPU affinity " + std::to_string(cpu) + ": " + std::strerror(rc);
    return false;
  }
  return true;
}

bool lock_all_memory(std::string* error) {
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    if (error != nullptr) {
      *error = std::string("mlockall: ") + std::strerror(errno) +
               " (needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK)";
    }
    return false;
  }
  return true;
}

void set_thread_name(const char* name) {
  pthread_setname_np(pthread_self(), name);
}

}  // namespace seamtrack::firmware
