#include "smoother.hpp"

#include <cmath>

#include <Eigen/Cholesky>

namespace rams::ramsctl {

void ForwardRecord::add(const core::AngleEngine<double>& engine, double t, const core::AngleOutput<double>& output) {
  const auto& state = engine.state();
  Node node;
  node.t = t;
  node.output = output;
  node.filtered = state.trace.filtered;
  if (node.filtered) {
    node.clock = state.trace.clock;
    node.increment = state.trace.increment;
    node.chain = state.trace.chain;
    node.rolled_back = state.trace.rolled_back;
    node.rolled_back_from = state.trace.rolled_back_from;
    node.v = engine.axis().v;
    node.rate_noise_row = state.trace.rate_noise_row;
    node.x_filtered = state.ekf.state();
    node.P_filtered = state.ekf.covariance();
    node.x_predicted = state.trace.predicted.state();
    node.P_predicted = state.trace.predicted.covariance();
    node.extra_variance = std::max(0.0, output.sigma * output.sigma - node.P_filtered(0, 0));
  }
  nodes_.push_back(node);
}

ForwardRecord::Matrix ForwardRecord::transition(const Node& node, const Node& before) {
  Matrix F = core::AngleEkf<double>::transition(node.v, node.clock - before.clock);
  F.row(core::AngleEkf<double>::rate_noise_index) = node.rate_noise_row.transpose();
  return F;
}

std::vector<core::AngleOutput<double>> ForwardRecord::smooth() const {
  const std::size_t n = nodes_.size();
  constexpr std::size_t none = static_cast<std::size_t>(-1);
  // Predecessor of each node in its chain, and the dead branches left by onset rollbacks.
  std::vector<std::size_t> predecessor(n, none);
  std::vector<std::size_t> dead_base(n, none);  // a dead node: the live node its branch left from
  std::vector<char> dead(n, 0);
  for (std::size_t k = 1; k < n; ++k) {
    const Node& node = nodes_[k];
    if (!node.filtered) continue;
    std::size_t p = k - 1;
    if (node.rolled_back) {
      std::size_t j = k;
      while (j > 0 && nodes_[j - 1].t >= node.rolled_back_from) --j;  // j: the snapshot's sample
      for (std::size_t i = j; i < k; ++i) dead[i] = 1;
      p = j > 0 ? j - 1 : none;
      for (std::size_t i = j; i < k; ++i) dead_base[i] = p;
    }
    if (p != none && nodes_[p].filtered && nodes_[p].chain == node.chain) predecessor[k] = p;
  }
  for (std::size_t i = 0; i < n; ++i)
    if (dead[i] && (dead_base[i] == none || !nodes_[dead_base[i]].filtered ||
                    nodes_[dead_base[i]].chain != nodes_[i].chain))
      dead_base[i] = none;

  std::vector<Vector> x(n);
  std::vector<Matrix> P(n);
  for (std::size_t k = 0; k < n; ++k) {
    x[k] = nodes_[k].x_filtered;
    P[k] = nodes_[k].P_filtered;
  }
  for (std::size_t k = n; k-- > 1;) {
    const std::size_t p = predecessor[k];
    if (p == none || dead[k]) continue;
    const Node& node = nodes_[k];
    const Node& before = nodes_[p];
    const Matrix F = transition(node, before);
    // G = P_p Fᵀ P_pred⁻¹, as Gᵀ = P_pred⁻¹ F P_p (both symmetric); a whisker on the diagonal for states the
    // filter holds exactly (zero variance).
    const Matrix predicted = node.P_predicted + Matrix::Identity() * 1e-24;
    const Matrix G = predicted.ldlt().solve(F * before.P_filtered).transpose();
    x[p] = before.x_filtered + G * (x[k] - node.x_predicted);
    P[p] = before.P_filtered + G * (P[k] - node.P_predicted) * G.transpose();
  }
  // Dead branches: from the smoothed node they left from, with the gyro's increments (the live pass undid
  // their updates, so they have no filtered state of their own worth keeping).
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t base = dead_base[i];
    if (!dead[i] || base == none) continue;
    double increment = 0;
    // The process noise the forward pass added over the branch (its predictions' P minus the propagated P of
    // the sample before): without it the branch would be as certain as its base however far it runs.
    Matrix noise = Matrix::Zero();
    for (std::size_t j = base + 1; j <= i; ++j) {
      increment += nodes_[j].increment;
      const Matrix Fj = transition(nodes_[j], nodes_[j - 1]);
      noise += nodes_[j].P_predicted - Fj * nodes_[j - 1].P_filtered * Fj.transpose();
    }
    const Matrix F = core::AngleEkf<double>::transition(nodes_[i].v, nodes_[i].clock - nodes_[base].clock);
    x[i] = F * x[base];
    x[i](0) += increment;
    P[i] = F * P[base] * F.transpose() + noise;
  }
  std::vector<core::AngleOutput<double>> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    out[k] = nodes_[k].output;
    if (!nodes_[k].filtered) continue;
    out[k].theta_unwrapped = x[k](0);
    out[k].theta = core::wrapAngle(x[k](0));
    out[k].sigma = std::sqrt(std::max(P[k](0, 0), 0.0) + nodes_[k].extra_variance);
    out[k].bias_along_axis = nodes_[k].v.dot(x[k].segment<3>(1));
  }
  return out;
}

}  // namespace rams::ramsctl
