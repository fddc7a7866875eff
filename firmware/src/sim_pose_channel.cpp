// The simulation pose channel (see sim_pose_channel.hpp).
#include "seamtrack/firmware/sim_pose_channel.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <cerrno>
#include <cstring>
#include <new>

namespace seamtrack::firmware {

namespace {

using Word = std::atomic<std::uint64_t>;
static_assert(Word::is_always_lock_free, "the pose channel needs lock-free 64-bit atomics");

constexpr std::uint64_t kMagic = 0x31534F5045534553ull;  // "SESEPOS1" as LE bytes
constexpr std::uint32_t kVersion = 1;
// Entries this close to being overwritten are not read (the writer may be
// about to reuse them).
constexpr std::uint64_t kGuardEntries = 2;

struct ChannelHeader {
  Word magic;
  Word version_capacity;  // version << 32 | capacity
  Word count;             // entries completed
  Word reserved[5];
};
static_assert(sizeof(ChannelHeader) == 64);

// t_ns (int64 bits), p_mm x y z, q w x y z (doubles' bits).
constexpr int kWords = 8;
struct Entry {
  Word seq;
  Word w[kWords];
};
static_assert(sizeof(Entry) == 72);

std::size_t bytes_for(std::size_t capacity) {
  return sizeof(ChannelHeader) + capacity * sizeof(Entry);
}
ChannelHeader* header_of(void* map) {
  return static_cast<ChannelHeader*>(map);
}
const ChannelHeader* header_of(const void* map) {
  return static_cast<const ChannelHeader*>(map);
}
Entry* entries_of(void* map) {
  return reinterpret_cast<Entry*>(static_cast<char*>(map) + sizeof(ChannelHeader));
}
const Entry* entries_of(const void* map) {
  return reinterpret_cast<const Entry*>(static_cast<const char*>(map) + sizeof(ChannelHeader));
}

std::string errno_text(const std::filesystem::path& file, const char* what) {
  return file.string() + ": " + what + ": " + std::strerror(errno);
}

}  // namespace

std::string_view to_string(PoseLookup r) {
  switch (r) {
    case PoseLookup::kOk:
      return "ok";
    case PoseLookup::kEmpty:
      return "no pose written yet";
    case PoseLookup::kNotYet:
      return "pose not yet written (the simulator is behind)";
    case PoseLookup::kTooOld:
      return "pose older than the ring holds";
    case PoseLookup::kOverwritten:
      return "pose overwritten during the lookup";
  }
  return "?";
}

// ---------------------------------------------------------------- writer ---
std::unique_ptr<PoseChannelWriter> PoseChannelWriter::create(const std::filesystem::path& file,
                                                             std::size_t capacity,
                                                             std::string* error) {
  if (capacity < 4 || capacity > kPoseChannelMaxCapacity) {
    *error = file.string() + ": capacity " + std::to_string(capacity) + " outside 4.." +
             std::to_string(kPoseChannelMaxCapacity);
    return nullptr;
  }
  const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    *error = errno_text(file, "cannot create");
    return nullptr;
  }
  const std::size_t bytes = bytes_for(capacity);
  if (ftruncate(fd, static_cast<off_t>(bytes)) != 0) {
    *error = errno_text(file, "cannot size");
    ::close(fd);
    return nullptr;
  }
  void* map = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) {
    *error = errno_text(file, "cannot map");
    return nullptr;
  }
  // The file is zero-filled; construct the atomics in place.
  auto* h = new (map) ChannelHeader{};
  Entry* e = entries_of(map);
  for (std::size_t i = 0; i < capacity; ++i) new (&e[i]) Entry{};
  h->version_capacity.store((static_cast<std::uint64_t>(kVersion) << 32) | capacity,
                            std::memory_order_relaxed);
  h->count.store(0, std::memory_order_relaxed);
  h->magic.store(kMagic, std::memory_order_release);
  std::unique_ptr<PoseChannelWriter> w(new PoseChannelWriter());
  w->map_ = map;
  w->bytes_ = bytes;
  w->capacity_ = capacity;
  return w;
}

PoseChannelWriter::~PoseChannelWriter() {
  if (map_) munmap(map_, bytes_);
}

bool PoseChannelWriter::write(Nanos t_sensor_ns, const Transform& T_B_S) {
  if (written_ > 0 && t_sensor_ns <= last_t_) return false;
  const std::uint64_t i = written_;
  Entry& e = entries_of(map_)[i % capacity_];
  e.seq.store(2 * i + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  const Eigen::Vector3d p = T_B_S.translation();
  const Eigen::Quaterniond q(T_B_S.linear());
  const std::uint64_t words[kWords] = {
      static_cast<std::uint64_t>(t_sensor_ns), std::bit_cast<std::uint64_t>(p.x()),
      std::bit_cast<std::uint64_t>(p.y()),     std::bit_cast<std::uint64_t>(p.z()),
      std::bit_cast<std::uint64_t>(q.w()),     std::bit_cast<std::uint64_t>(q.x()),
      std::bit_cast<std::uint64_t>(q.y()),     std::bit_cast<std::uint64_t>(q.z())};
  for (int k = 0; k < kWords; ++k) e.w[k].store(words[k], std::memory_order_relaxed);
  e.seq.store(2 * i + 2, std::memory_order_release);
  header_of(map_)->count.store(i + 1, std::memory_order_release);
  written_ = i + 1;
  last_t_ = t_sensor_ns;
  return true;
}

// ---------------------------------------------------------------- reader ---
std::unique_ptr<PoseChannelReader> PoseChannelReader::open(const std::filesystem::path& file,
                                                           std::string* error) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *error = errno_text(file, "cannot open the pose channel");
    return nullptr;
  }
  struct stat st {};
  if (fstat(fd, &st) != 0) {
    *error = errno_text(file, "cannot stat");
    ::close(fd);
    return nullptr;
  }
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size < sizeof(ChannelHeader)) {
    ::close(fd);
    *error = file.string() + ": not a pose channel (" + std::to_string(size) + " bytes)";
    return nullptr;
  }
  const void* map = mmap(nullptr, size, PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) {
    *error = errno_text(file, "cannot map");
    return nullptr;
  }
  const ChannelHeader* h = header_of(map);
  const std::uint64_t vc = h->version_capacity.load(std::memory_order_relaxed);
  const std::size_t capacity = static_cast<std::size_t>(vc & 0xFFFFFFFFu);
  std::string why;
  if (h->magic.load(std::memory_order_acquire) != kMagic) {
    why = "not a pose channel (bad magic)";
  } else if ((vc >> 32) != kVersion) {
    why = "pose channel version " + std::to_string(vc >> 32) + ", this build reads " +
          std::to_string(kVersion);
  } else if (capacity < 4 || capacity > kPoseChannelMaxCapacity || bytes_for(capacity) != size) {
    why = "pose channel size " + std::to_string(size) + " bytes does not match its capacity " +
          std::to_string(capacity);
  }
  if (!why.empty()) {
    munmap(const_cast<void*>(map), size);
    *error = file.string() + ": " + why;
    return nullptr;
  }
  std::unique_ptr<PoseChannelReader> r(new PoseChannelReader());
  r->map_ = map;
  r->bytes_ = size;
  r->capacity_ = capacity;
  return r;
}

PoseChannelReader::~PoseChannelReader() {
  if (map_) munmap(const_cast<void*>(map_), bytes_);
}

bool PoseChannelReader::read_entry(std::uint64_t i, double* t_ns, Transform* T) const {
  const Entry& e = entries_of(map_)[i % capacity_];
  const std::uint64_t s1 = e.seq.load(std::memory_order_acquire);
  if (s1 != 2 * i + 2) return false;
  std::uint64_t w[kWords];
  for (int k = 0; k < kWords; ++k) w[k] = e.w[k].load(std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_acquire);
  if (e.seq.load(std::memory_order_relaxed) != s1) return false;
  *t_ns = static_cast<double>(static_cast<std::int64_t>(w[0]));
  if (T) {
    const Eigen::Quaterniond q(std::bit_cast<double>(w[4]), std::bit_cast<double>(w[5]),
                               std::bit_cast<double>(w[6]), std::bit_cast<double>(w[7]));
    *T = Transform::Identity();
    T->linear() = q.normalized().toRotationMatrix();
    T->translation() = Eigen::Vector3d(std::bit_cast<double>(w[1]), std::bit_cast<double>(w[2]),
                                       std::bit_cast<double>(w[3]));
  }
  return true;
}

PoseLookup PoseChannelReader::newest(Nanos* t_ns) const {
  const std::uint64_t n = header_of(map_)->count.load(std::memory_order_acquire);
  if (n == 0) return PoseLookup::kEmpty;
  double t = 0.0;
  if (!read_entry(n - 1, &t, nullptr)) return PoseLookup::kOverwritten;
  *t_ns = static_cast<Nanos>(t);
  return PoseLookup::kOk;
}

PoseLookup PoseChannelReader::at(double t_ns, Transform* T_B_S) const {
  const std::uint64_t n = header_of(map_)->count.load(std::memory_order_acquire);
  if (n == 0) return PoseLookup::kEmpty;
  double t_hi = 0.0;
  if (!read_entry(n - 1, &t_hi, nullptr)) return PoseLookup::kOverwritten;
  if (t_ns > t_hi) return PoseLookup::kNotYet;
  const std::uint64_t cap = capacity_;
  std::uint64_t lo = n > cap - kGuardEntries ? n - (cap - kGuardEntries) : 0;
  double t_lo = 0.0;
  if (!read_entry(lo, &t_lo, nullptr)) return PoseLookup::kOverwritten;
  if (t_ns < t_lo) return PoseLookup::kTooOld;
  // Largest i in [lo, n - 1] with t_i <= t_ns.
  std::uint64_t a = lo, b = n - 1;
  while (a < b) {
    const std::uint64_t m = a + (b - a + 1) / 2;
    double t_m = 0.0;
    if (!read_entry(m, &t_m, nullptr)) return PoseLookup::kOverwritten;
    if (t_m <= t_ns) {
      a = m;
    } else {
      b = m - 1;
    }
  }
  double t0 = 0.0;
  Transform T0;
  if (!read_entry(a, &t0, &T0)) return PoseLookup::kOverwritten;
  if (a == n - 1 || t_ns == t0) {
    *T_B_S = T0;
    return PoseLookup::kOk;
  }
  double t1 = 0.0;
  Transform T1;
  if (!read_entry(a + 1, &t1, &T1)) return PoseLookup::kOverwritten;
  const double u = (t_ns - t0) / (t1 - t0);
  const Eigen::Quaterniond q0(T0.linear()), q1(T1.linear());
  *T_B_S = Transform::Identity();
  T_B_S->linear() = q0.slerp(u, q1).toRotationMatrix();
  T_B_S->translation() = (1.0 - u) * T0.translation() + u * T1.translation();
  return PoseLookup::kOk;
}

}  // namespace seamtrack::firmware
