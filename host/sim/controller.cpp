#include "host/sim/controller.h"

#include <Eigen/Dense>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace hoplan::sim {

double angle_diff(double a, double b) {
  const double period = 2.0 * std::numbers::pi;
  double d = std::fmod(a - b + 0.5 * period, period);
  if (d < 0.0) d += period;
  return d - 0.5 * period;
}

FittedProfiles fit_profiles(const std::vector<scene::Pose>& poses, double dt, double jerk_penalty, double curvature_rate_penalty,
                            double initial_curvature_penalty) {
  const int m = static_cast<int>(poses.size()) - 1;  // displacements
  if (m < 3) throw std::invalid_argument("tracker: need at least 4 reference poses, got " + std::to_string(poses.size()));
  // Velocity and acceleration: displacement_k = dt (v0 + dt sum_{i<k} a_i) (cos h_k, sin h_k).
  Eigen::VectorXd y(2 * m);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * m, m);
  Eigen::VectorXd dh(m);
  for (int k = 0; k < m; ++k) {
    const auto& a = poses[static_cast<size_t>(k)];
    const auto& b = poses[static_cast<size_t>(k + 1)];
    y(2 * k) = b.x - a.x, y(2 * k + 1) = b.y - a.y;
    dh(k) = angle_diff(b.heading, a.heading);
    const double c = std::cos(a.heading), s = std::sin(a.heading);
    A(2 * k, 0) = c * dt, A(2 * k + 1, 0) = s * dt;
    for (int j = 1; j <= k; ++j) A(2 * k, j) = c * dt * dt, A(2 * k + 1, j) = s * dt * dt;
  }
  // Jerk penalty on differences of consecutive accelerations (m - 1 of them).
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(m - 2, m);
  for (int r = 0; r < m - 2; ++r) R(r, r + 1) = -1.0, R(r, r + 2) = 1.0;
  const Eigen::MatrixXd H = A.transpose() * A + jerk_penalty * R.transpose() * R;
  const Eigen::VectorXd x = H.completeOrthogonalDecomposition().solve(A.transpose() * y);
  FittedProfiles f;
  f.acceleration.assign(x.data() + 1, x.data() + m);
  f.velocity.resize(static_cast<size_t>(m));
  f.velocity[0] = x(0);
  double cum = 0.0;
  for (int k = 1; k < m; ++k) cum += f.acceleration[static_cast<size_t>(k - 1)] * dt, f.velocity[static_cast<size_t>(k)] = x(0) + cum;
  // Curvature and its rate: heading change_k = dt v_k (kappa_0 + dt sum_{i<k} kappa_dot_i).
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(m, m);
  for (int k = 0; k < m; ++k) {
    const double v = f.velocity[static_cast<size_t>(k)];
    B(k, 0) = v * dt;
    for (int j = 1; j <= k; ++j) B(k, j) = v * dt * dt;
  }
  Eigen::MatrixXd Q = curvature_rate_penalty * Eigen::MatrixXd::Identity(m, m);
  Q(0, 0) = initial_curvature_penalty;
  const Eigen::VectorXd z = (B.transpose() * B + Q).completeOrthogonalDecomposition().solve(B.transpose() * dh);
  f.curvature_rate.assign(z.data() + 1, z.data() + m);
  f.curvature.resize(static_cast<size_t>(m));
  f.curvature[0] = z(0);
  cum = 0.0;
  for (int k = 1; k < m; ++k) cum += f.curvature_rate[static_cast<size_t>(k - 1)] * dt, f.curvature[static_cast<size_t>(k)] = z(0) + cum;
  return f;
}

namespace {
double interp(double t, const std::vector<double>& ts, const std::vector<double>& vs) {
  // np.interp: clamped at both ends.
  if (t <= ts.front()) return vs.front();
  if (t >= ts.back()) return vs.back();
  const auto it = std::upper_bound(ts.begin(), ts.end(), t);
  const size_t i = static_cast<size_t>(it - ts.begin());
  const double u = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
  return vs[i - 1] + u * (vs[i] - vs[i - 1]);
}
}  // namespace

TrackingReference fit_reference(const Trajectory& traj, const LqrParameters& p) {
  // Reference profiles from the trajectory's poses resampled every dt from its start.
  const auto dt_us = static_cast<std::int64_t>(p.discretization_time * 1e6);
  std::vector<std::int64_t> times;
  for (std::int64_t t = traj.start_us(); t < traj.end_us(); t += dt_us) times.push_back(t);
  if (times.back() + dt_us <= traj.end_us()) times.push_back(times.back() + dt_us);
  std::vector<scene::Pose> poses;
  poses.reserve(times.size());
  for (auto t : times) poses.push_back(traj.at(t));
  TrackingReference ref;
  ref.profiles = fit_profiles(poses, p.discretization_time, p.jerk_penalty, p.curvature_rate_penalty, p.initial_curvature_penalty);
  ref.times_s.resize(times.size() - 1);
  for (size_t i = 0; i + 1 < times.size(); ++i) ref.times_s[i] = static_cast<double>(times[i]) * 1e-6;
  return ref;
}

Command lqr_track(const scene::EgoState& ego, std::int64_t now_us, const Trajectory& traj, const LqrParameters& p,
                  const scene::VehicleParameters& vehicle) {
  return lqr_track(ego, now_us, traj, fit_reference(traj, p), p, vehicle);
}

Command lqr_track(const scene::EgoState& ego, std::int64_t now_us, const Trajectory& traj, const TrackingReference& ref,
                  const LqrParameters& p, const scene::VehicleParameters& vehicle) {
  // Initial errors in the reference frame at now.
  const scene::Pose ref0 = traj.at(now_us);
  const double ex = ego.rear_axle.x - ref0.x, ey = ego.rear_axle.y - ref0.y;
  const double lateral_error = -ex * std::sin(ref0.heading) + ey * std::cos(ref0.heading);
  const double heading_error = angle_diff(ego.rear_axle.heading, ref0.heading);
  const double v0 = ego.vx;
  const FittedProfiles& f = ref.profiles;
  const std::vector<double>& ts = ref.times_s;
  const double now_s = static_cast<double>(now_us) * 1e-6;
  const double v_ref = interp(now_s + p.tracking_horizon * p.discretization_time, ts, f.velocity);
  std::vector<double> kappa(static_cast<size_t>(p.tracking_horizon));
  for (int k = 0; k < p.tracking_horizon; ++k) kappa[static_cast<size_t>(k)] = interp(now_s + k * p.discretization_time, ts, f.curvature);

  if (v_ref <= p.stopping_velocity && v0 <= p.stopping_velocity) return {-p.stopping_proportional_gain * (v0 - v_ref), 0.0};

  // Longitudinal: v_N = v0 + N dt a; minimise Q (v_N - v_ref)^2 + R a^2.
  const double bl = p.tracking_horizon * p.discretization_time;
  const double accel = -(bl * p.q_longitudinal * (v0 - v_ref)) / (bl * p.q_longitudinal * bl + p.r_longitudinal);
  // Lateral: compose the linear time-varying dynamics over the horizon.
  const double dt = p.discretization_time, L = vehicle.wheel_base;
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  Eigen::Vector3d B = Eigen::Vector3d::Zero(), g = Eigen::Vector3d::Zero();
  const Eigen::Vector3d input(0.0, 0.0, dt);
  for (int k = 0; k < p.tracking_horizon; ++k) {
    const double v = v0 + accel * dt * k;  // the velocity profile under the chosen acceleration
    Eigen::Matrix3d Ak = Eigen::Matrix3d::Identity();
    Ak(0, 1) = v * dt;
    Ak(1, 2) = v * dt / L;
    const Eigen::Vector3d affine(0.0, -v * kappa[static_cast<size_t>(k)] * dt, 0.0);
    A = Ak * A;
    B = Ak * B + input;
    g = Ak * g + affine;
  }
  const Eigen::Vector3d x0(lateral_error, heading_error, ego.steering_angle);
  Eigen::Vector3d err = A * x0 + g;  // reference state is zero
  err(1) = angle_diff(err(1), 0.0);
  err(2) = angle_diff(err(2), 0.0);
  const Eigen::Matrix3d Q = Eigen::Vector3d(p.q_lateral[0], p.q_lateral[1], p.q_lateral[2]).asDiagonal();
  const double denom = B.dot(Q * B) + p.r_lateral;
  const double steering_rate = -B.dot(Q * err) / denom;
  return {accel, steering_rate};
}

scene::EgoState propagate(const scene::EgoState& s, const Command& c, std::int64_t next_time_us, const BicycleParameters& p,
                          const scene::VehicleParameters& vehicle) {
  const double dt = static_cast<double>(next_time_us - s.timestamp_us) * 1e-6;
  if (!(dt > 0.0)) throw std::invalid_argument("bicycle model: the next time must be after the current one");
  // First-order lags on the commands.
  const double accel = s.ax + dt / (dt + p.accel_time_constant) * (c.acceleration - s.ax);
  const double ideal_steer = s.steering_angle + dt * c.steering_rate;
  const double steer = s.steering_angle + dt / (dt + p.steering_angle_time_constant) * (ideal_steer - s.steering_angle);
  const double steering_rate = (steer - s.steering_angle) / dt;
  // Derivatives at the current state, forward Euler.
  const double v = s.vx, h = s.rear_axle.heading;
  const double yaw_dot = v * std::tan(s.steering_angle) / vehicle.wheel_base;
  scene::EgoState n;
  n.timestamp_us = next_time_us;
  n.rear_axle = {s.rear_axle.x + v * std::cos(h) * dt, s.rear_axle.y + v * std::sin(h) * dt, scene::wrap_angle(h + yaw_dot * dt)};
  n.vx = v + accel * dt;
  n.vy = 0.0;
  n.steering_angle = std::clamp(s.steering_angle + steering_rate * dt, -p.max_steering_angle, p.max_steering_angle);
  n.yaw_rate = n.vx * std::tan(n.steering_angle) / vehicle.wheel_base;
  n.yaw_acceleration = (n.yaw_rate - s.yaw_rate) / dt;
  n.ax = accel;
  n.ay = 0.0;
  return n;
}

std::vector<scene::EgoState> roll_out(const scene::EgoState& ego, const Trajectory& traj, int steps, const LqrParameters& p,
                                      const BicycleParameters& bicycle, const scene::VehicleParameters& vehicle) {
  const TrackingReference ref = fit_reference(traj, p);
  const auto dt_us = static_cast<std::int64_t>(p.discretization_time * 1e6);
  std::vector<scene::EgoState> out;
  out.reserve(static_cast<std::size_t>(std::max(0, steps)));
  scene::EgoState s = ego;
  for (int k = 0; k < steps && traj.covers(s.timestamp_us); ++k) {
    s = propagate(s, lqr_track(s, s.timestamp_us, traj, ref, p, vehicle), s.timestamp_us + dt_us, bicycle, vehicle);
    out.push_back(s);
  }
  return out;
}

}  // namespace hoplan::sim
