#include "host/metrics/savgol.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace hoplan::metrics {

namespace {
double factorial(int n) {
  double f = 1.0;
  for (int i = 2; i <= n; ++i) f *= i;
  return f;
}
}  // namespace

// Natural order: coefficient j weighs the sample at relative position j - pos.
std::vector<double> savgol_coefficients(int window_length, int polyorder, int deriv, double delta) {
  if (polyorder >= window_length) throw std::invalid_argument("savgol: polyorder must be less than window_length");
  const int halflen = window_length / 2;
  const double pos = window_length % 2 == 0 ? halflen - 0.5 : halflen;
  Eigen::MatrixXd A(polyorder + 1, window_length);
  for (int j = 0; j < window_length; ++j)
    for (int o = 0; o <= polyorder; ++o) A(o, j) = std::pow(static_cast<double>(j) - pos, o);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(polyorder + 1);
  if (deriv <= polyorder) y(deriv) = factorial(deriv) / std::pow(delta, deriv);
  // Minimum-norm solution of the underdetermined A c = y (numpy.linalg.lstsq).
  const Eigen::VectorXd c = A.completeOrthogonalDecomposition().solve(y);
  return {c.data(), c.data() + window_length};
}

std::vector<double> savgol_filter(const std::vector<double>& x, int window_length, int polyorder, int deriv, double delta) {
  const int n = static_cast<int>(x.size());
  if (window_length > n) throw std::invalid_argument("savgol: window_length exceeds the signal length");
  const std::vector<double> c = savgol_coefficients(window_length, polyorder, deriv, delta);
  // convolve1d(mode='constant'): y[i] = sum_j c[j] x[i + j - start], with
  // start = halflen for odd windows and halflen - 1 for even ones (scipy's origin shift).
  const int halflen = window_length / 2;
  const int start = window_length % 2 == 0 ? halflen - 1 : halflen;
  std::vector<double> y(static_cast<size_t>(n), 0.0);
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    for (int j = 0; j < window_length; ++j) {
      const int k = i + j - start;
      if (k >= 0 && k < n) s += c[static_cast<size_t>(j)] * x[static_cast<size_t>(k)];
    }
    y[static_cast<size_t>(i)] = s;
  }
  // Edges: fit a polynomial to the first / last window, evaluate (the derivative) there.
  auto fit_edge = [&](int w0, int i0, int i1) {
    Eigen::MatrixXd V(window_length, polyorder + 1);
    Eigen::VectorXd b(window_length);
    for (int j = 0; j < window_length; ++j) {
      for (int o = 0; o <= polyorder; ++o) V(j, o) = std::pow(static_cast<double>(j), o);
      b(j) = x[static_cast<size_t>(w0 + j)];
    }
    const Eigen::VectorXd p = V.colPivHouseholderQr().solve(b);  // coefficients, low order first
    for (int i = i0; i < i1; ++i) {
      const double t = i - w0;
      double v = 0.0;
      for (int o = deriv; o <= polyorder; ++o) v += p(o) * factorial(o) / factorial(o - deriv) * std::pow(t, o - deriv);
      y[static_cast<size_t>(i)] = v / std::pow(delta, deriv);
    }
  };
  fit_edge(0, 0, halflen);
  fit_edge(n - window_length, n - halflen, n);
  return y;
}

std::vector<double> approximate_derivatives(const std::vector<double>& y, const std::vector<double>& t, int window_length,
                                            int polyorder, int deriv) {
  const int w = std::min(window_length, static_cast<int>(t.size()));
  if (polyorder >= w) throw std::invalid_argument("approximate_derivatives: too few samples for the polynomial order");
  double mean = 0.0;
  for (size_t i = 1; i < t.size(); ++i) {
    if (!(t[i] > t[i - 1])) throw std::invalid_argument("approximate_derivatives: times are not increasing");
    mean += t[i] - t[i - 1];
  }
  mean /= static_cast<double>(t.size() - 1);
  return savgol_filter(y, w, polyorder, deriv, mean);
}

double round_to(double x, int decimals) {
  const double f = std::pow(10.0, decimals);
  return std::nearbyint(x * f) / f;  // default rounding mode: half to even, as numpy
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

}  // namespace hoplan::metrics
