// Replaces the global operator new and delete of a test executable so that
// the test can count heap allocations (the no-allocation promises: vision's
// Pipeline::process(), the daemon's vision thread).
//
// Use: include this header in exactly ONE translation unit of the test
// executable (replacement allocation functions must be defined once, not
// inline), and define in that executable
//   void seamtrack::test::on_allocation() noexcept;
// which every operator new calls before it allocates. It must not allocate
// itself (it runs inside operator new); an atomic counter and a flag that
// says when to count are what it is for. ASan replaces these operators too:
// a test built with this header carries the label no_asan.
//
// Every new is malloc and every delete free (on purpose: -Wmismatched-new-delete
// is silenced for the including file).
#pragma once

#include <cstdlib>
#include <new>

#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace seamtrack::test {
// Called by every replaced operator new before it allocates.
void on_allocation() noexcept;
}  // namespace seamtrack::test

void* operator new(std::size_t n) {
  seamtrack::test::on_allocation();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  return ::operator new(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  seamtrack::test::on_allocation();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept {
  return ::operator new(n, t);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
