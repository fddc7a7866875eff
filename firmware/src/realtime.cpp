#include "seamtrack/firmware/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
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

bool lock_hot_memory(std::span<const std::string_view> libraries, std::string* error) {
  char exe[4096] = {};
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  const std::string_view self = n > 0 ? std::string_view(exe, static_cast<std::size_t>(n)) : "";
  std::FILE* maps = std::fopen("/proc/self/maps", "r");
  if (maps == nullptr) {
    if (error != nullptr) *error = std::string("/proc/self/maps: ") + std::strerror(errno);
    return false;
  }
  char line[4352];
  bool ok = true;
  while (std::fgets(line, sizeof line, maps) != nullptr) {
    unsigned long lo = 0, hi = 0, offset = 0, inode = 0;
    char perms[8] = {};
    char dev[16] = {};
    int name_at = 0;
    if (std::sscanf(line, "%lx-%lx %7s %lx %15s %lu %n", &lo, &hi, perms, &offset, dev, &inode,
                    &name_at) < 6) {
      continue;
    }
    std::string_view name(line + name_at);
    while (!name.empty() && (name.back() == '\n' || name.back() == ' ')) name.remove_suffix(1);
    if (perms[0] != 'r') continue;  // guard pages and reserved address space
    bool lock = false;
    if (inode == 0) {
      const bool anonymous = name.empty() || name == "[heap]";
      lock = anonymous && perms[1] == 'w' && perms[3] == 'p' && hi - lo <= kMaxPrefaultBytes;
    } else if (name == self) {
      lock = true;
    } else {
      const std::size_t slash = name.rfind('/');
      const std::string_view base = slash == std::string_view::npos ? name : name.substr(slash + 1);
      for (std::string_view lib : libraries) lock = lock || base.starts_with(lib);
    }
    if (lock && mlock(reinterpret_cast<void*>(lo), hi - lo) != 0) {
      if (ok && error != nullptr) {
        *error = "mlock " + std::string(name.empty() ? "[anonymous]" : name) + ": " +
                 std::strerror(errno) + " (needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK)";
      }
      ok = false;
    }
  }
  std::fclose(maps);
  return ok;
}

bool lock_thread_stack(std::string* error) {
  pthread_attr_t attr;
  if (pthread_getattr_np(pthread_self(), &attr) != 0) {
    if (error != nullptr) *error = "pthread_getattr_np failed";
    return false;
  }
  void* addr = nullptr;
  std::size_t size = 0;
  pthread_attr_getstack(&attr, &addr, &size);
  pthread_attr_destroy(&attr);
  if (mlock(addr, size) != 0) {
    if (error != nullptr) {
      *error = "mlock of the thread's stack (" + std::to_string(size >> 10) +
               " KiB): " + std::strerror(errno);
    }
    return false;
  }
  return true;
}

bool memory_usage(std::size_t* locked_bytes, std::size_t* resident_bytes) {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return false;
  char line[256];
  int found = 0;
  while (std::fgets(line, sizeof line, f) != nullptr) {
    unsigned long kib = 0;
    if (std::sscanf(line, "VmLck: %lu kB", &kib) == 1) {
      *locked_bytes = static_cast<std::size_t>(kib) * 1024;
      ++found;
    } else if (std::sscanf(line, "VmRSS: %lu kB", &kib) == 1) {
      *resident_bytes = static_cast<std::size_t>(kib) * 1024;
      ++found;
    }
  }
  std::fclose(f);
  return found == 2;
}

void set_thread_name(const char* name) {
  pthread_setname_np(pthread_self(), name);
}

}  // namespace seamtrack::firmware
