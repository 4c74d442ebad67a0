#pragma once
// nuPlan's TwoStageController (docs/simulation.md, Simulator): the LQR tracker turns the planned
// trajectory into acceleration and steering-rate commands, and the kinematic bicycle
// model, with its first-order command lags, propagates the ego by one step.
#include <cstdint>

#include "host/scene/scenario.h"
#include "host/scene/vehicle.h"
#include "host/sim/trajectory.h"

namespace hoplan::sim {

struct LqrParameters {
  double q_longitudinal = 10.0, r_longitudinal = 1.0;
  double q_lateral[3] = {1.0, 10.0, 0.0};
  double r_lateral = 1.0;
  double discretization_time = 0.1;
  int tracking_horizon = 10;
  double jerk_penalty = 1e-4;
  double curvature_rate_penalty = 1e-2;
  double initial_curvature_penalty = 1e-10;
  double stopping_proportional_gain = 0.5;
  double stopping_velocity = 0.2;
};

struct Command {
  double acceleration = 0.0;   // rear axle, m/s^2
  double steering_rate = 0.0;  // rad/s
};

// The tracker at time now_us for a trajectory covering it.
Command lqr_track(const scene::EgoState& ego, std::int64_t now_us, const Trajectory& trajectory,
                  const LqrParameters& p = {}, const scene::VehicleParameters& vehicle = scene::kPacifica);

// What the tracker fits to a trajectory (its velocity and curvature profiles, on the
// trajectory's poses every discretization_time from its start): the same at every time, so
// a rollout of one trajectory fits it once.
struct FittedProfiles {
  std::vector<double> velocity, acceleration, curvature, curvature_rate;
};
struct TrackingReference {
  std::vector<double> times_s;  // the profiles' sample times
  FittedProfiles profiles;
};
TrackingReference fit_reference(const Trajectory& trajectory, const LqrParameters& p = {});
// lqr_track with the reference fitted already (the same command).
Command lqr_track(const scene::EgoState& ego, std::int64_t now_us, const Trajectory& trajectory, const TrackingReference& reference,
                  const LqrParameters& p = {}, const scene::VehicleParameters& vehicle = scene::kPacifica);

struct BicycleParameters {
  double max_steering_angle = 1.0471975511965976;  // pi / 3
  double accel_time_constant = 0.2;
  double steering_angle_time_constant = 0.05;
};

// One forward-Euler step of dt seconds (the next state's timestamp is now + dt).
scene::EgoState propagate(const scene::EgoState& ego, const Command& command, std::int64_t next_time_us,
                          const BicycleParameters& p = {}, const scene::VehicleParameters& vehicle = scene::kPacifica);

// The least-squares profiles the tracker fits to poses sampled every dt (exposed for tests).
FittedProfiles fit_profiles(const std::vector<scene::Pose>& poses, double dt, double jerk_penalty, double curvature_rate_penalty,
                            double initial_curvature_penalty = 1e-10);

// The ego as the two-stage controller moves it when `trajectory` is held for `steps` steps
// of the tracker's discretization_time from ego's time (fewer if the trajectory ends
// first): what a planner's plan does once the tracker's lags act on it (PDM-Closed scores
// its proposals on such rollouts).
std::vector<scene::EgoState> roll_out(const scene::EgoState& ego, const Trajectory& trajectory, int steps, const LqrParameters& p = {},
                                      const BicycleParameters& bicycle = {}, const scene::VehicleParameters& vehicle = scene::kPacifica);

// ((a - b + pi) mod 2 pi) - pi, Python's floor modulo: nuPlan's angle_diff.
double angle_diff(double a, double b);

}  // namespace hoplan::sim
