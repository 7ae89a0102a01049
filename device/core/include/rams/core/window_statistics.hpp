// Mean and variance over the last N samples of a D-channel signal, O(1) per sample, no heap.
#pragma once

#include <algorithm>
#include <array>

#include "rams/core/types.hpp"

namespace rams::core {

template <class S, int D, int Capacity> class WindowStatistics {
 public:
  using Vec = Eigen::Matrix<S, D, 1>;
  static_assert(Capacity >= 2, "a window needs at least two samples");

  // Eigen leaves fixed-size vectors uninitialised: zero the ring once so that a copied engine never copies
  // indeterminate values (GCC 12 rightly warns about that).
  explicit WindowStatistics(int length = Capacity) {
    for (Vec& b : buffer_) b.setZero();
    reset(length);
  }

  // Empties the window; `length` samples (clamped to [2, Capacity]) form a full window.
  void reset(int length) {
    length_ = std::clamp(length, 2, Capacity);
    count_ = 0;
    head_ = 0;
    reference_.setZero();
    sum_.setZero();
    sum_squares_.setZero();
  }

  void push(const Vec& x) {
    if (count_ == 0) reference_ = x;
    const Vec shifted = x - reference_;
    if (count_ == length_) {
      const Vec& old = buffer_[static_cast<std::size_t>(head_)];
      sum_ -= old;
      sum_squares_ -= old.cwiseAbs2();
    } else {
      ++count_;
    }
    buffer_[static_cast<std::size_t>(head_)] = shifted;
    sum_ += shifted;
    sum_squares_ += shifted.cwiseAbs2();
    head_ = head_ + 1 == length_ ? 0 : head_ + 1;
    // Running sums lose precision in float as values drift from the reference: re-centre once per lap.
    if (head_ == 0) recentre();
  }

  int count() const { return count_; }
  int length() const { return length_; }
  bool full() const { return count_ == length_; }
  Vec mean() const { return reference_ + sum_ / S(std::max(count_, 1)); }
  // Population variance per channel (1/N), clamped at zero against rounding.
  Vec variance() const {
    const S n = S(std::max(count_, 1));
    const Vec m = sum_ / n;
    return (sum_squares_ / n - m.cwiseAbs2()).cwiseMax(S(0));
  }

 private:
  void recentre() {
    const Vec m = sum_ / S(count_);
    reference_ += m;
    sum_.setZero();
    sum_squares_.setZero();
    for (int i = 0; i < count_; ++i) {
      Vec& b = buffer_[static_cast<std::size_t>(i)];
      b -= m;
      sum_ += b;
      sum_squares_ += b.cwiseAbs2();
    }
  }

  std::array<Vec, Capacity> buffer_;
  Vec reference_, sum_, sum_squares_;
  int length_ = Capacity, count_ = 0, head_ = 0;
};

}  // namespace rams::core
