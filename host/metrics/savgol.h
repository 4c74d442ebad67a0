#pragma once
// Savitzky-Golay filtering exactly as scipy.signal.savgol_filter computes it with its
// default mode 'interp': the least-squares convolution coefficients (for an even window
// the evaluation point sits half a sample between the two middle samples, and
// ndimage.convolve1d centres the kernel as scipy does), zero padding in the interior
// convolution, and the first and last window_length/2 samples replaced by a polynomial
// fitted to the first and last window. nuPlan's comfort metrics use it (docs/simulation.md, Metrics).
#include <vector>

namespace hoplan::metrics {

std::vector<double> savgol_coefficients(int window_length, int polyorder, int deriv = 0, double delta = 1.0);
std::vector<double> savgol_filter(const std::vector<double>& x, int window_length, int polyorder, int deriv = 0, double delta = 1.0);

// nuPlan's approximate_derivatives: window min(window, n), delta = the mean time step.
std::vector<double> approximate_derivatives(const std::vector<double>& y, const std::vector<double>& t, int window_length,
                                            int polyorder, int deriv);
// numpy.round(x, decimals) (half to even).
double round_to(double x, int decimals);
// numpy.percentile with linear interpolation.
double percentile(std::vector<double> v, double q);

}  // namespace hoplan::metrics
