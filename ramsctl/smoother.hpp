#pragma once
// `ramsctl replay --smooth`: a Rauch–Tung–Striebel pass backwards over the engine's own forward pass.
// The engine keeps, per sample, its prediction, the filter clock and where the prediction came from
// (AngleEngineState::trace, EkfParams::keep_trace); the filtered state is the engine's after the sample. The
// backward pass combines them with the transition of the same filter (AngleEkf::transition), so the model is
// the engine's, not a copy: x̂ₚ = x̂ₚ|ₚ + G (x̂ₖ - x̂ₖ|ₚ), G = Pₚ|ₚ Fᵀ Pₖ|ₚ⁻¹ over the full state [θ, b, r, u]
// (u's row of F from the trace: the moving updates' correlated rate noise, lever_model.hpp).
// A filter reset (a new zero, a gap that lost the angle) starts a new chain; a re-reference (axis refit)
// moves the prediction with the filter, so each sample keeps the reference the live output had; an onset
// rollback makes the stop's last samples a dead branch: they are filled in from the smoothed sample before
// with the gyro's increments. Host only (heap: the record of a whole file).
#include <cstdint>
#include <vector>

#include "rams/core/angle_engine.hpp"

namespace rams::ramsctl {

class ForwardRecord {
 public:
  using Vector = core::AngleEkf<double>::Vector;
  using Matrix = core::AngleEkf<double>::Matrix;

  // After each engine.update(sample) of the pass, in order (the engine built with EkfParams::keep_trace).
  void add(const core::AngleEngine<double>& engine, double t, const core::AngleOutput<double>& output);
  std::size_t size() const { return nodes_.size(); }

  // Smoothed outputs, one per add(): θ, θ unwrapped and sigma replaced where the filter ran, else as live.
  std::vector<core::AngleOutput<double>> smooth() const;

 private:
  struct Node {
    bool filtered = false;
    double t = 0, clock = 0, increment = 0;
    uint32_t chain = 0;
    bool rolled_back = false;
    double rolled_back_from = 0;
    Eigen::Vector3d v = Eigen::Vector3d::UnitX();
    Vector rate_noise_row = Vector::Unit(core::AngleEkf<double>::rate_noise_index);  // Trace::rate_noise_row
    Vector x_filtered = Vector::Zero(), x_predicted = Vector::Zero();
    Matrix P_filtered = Matrix::Zero(), P_predicted = Matrix::Zero();
    double extra_variance = 0;  // rad², what the engine's sigma adds to the filter's (modelAngleVariance)
    core::AngleOutput<double> output{};
  };
  // F from `before` into `node`'s prediction.
  static Matrix transition(const Node& node, const Node& before);
  std::vector<Node> nodes_;
};

}  // namespace rams::ramsctl
