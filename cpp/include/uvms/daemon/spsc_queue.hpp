// Lock-free, allocation-free single-producer single-consumer ring buffer: the hand-off between the LCM
// I/O thread and the real-time control thread (one queue per direction and message kind). Storage is
// inline (no heap); T must be trivially copyable so push/pop are plain copies. push() on a full queue
// fails (the caller counts the drop) instead of blocking or overwriting.
#pragma once
#include <array>
#include <atomic>
#include <cstddef>
#include <type_traits>

namespace uvms::daemon {

template <class T, std::size_t Capacity>
class SpscQueue {
  static_assert(std::is_trivially_copyable<T>::value, "SpscQueue holds trivially copyable types");
  static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "Capacity must be a power of two");

 public:
  // Producer side.
  bool push(const T& v) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cache_ == Capacity) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ == Capacity) return false;
    }
    slots_[head & (Capacity - 1)] = v;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }
  // Consumer side.
  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    out = slots_[tail & (Capacity - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }
  // Consumer side: drop everything but the newest element; false if empty.
  bool popLatest(T& out) noexcept {
    bool any = false;
    while (pop(out)) any = true;
    return any;
  }
  std::size_t sizeApprox() const noexcept {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }
  static constexpr std::size_t capacity() noexcept { return Capacity; }

 private:
  alignas(64) std::atomic<std::size_t> head_{0};
  std::size_t tail_cache_ = 0;  // producer's view of tail
  alignas(64) std::atomic<std::size_t> tail_{0};
  std::size_t head_cache_ = 0;  // consumer's view of head
  alignas(64) std::array<T, Capacity> slots_{};
};

}  // namespace uvms::daemon
