#pragma once
// The hoplan planner: Fig. 1 of the paper as a closed-loop planner. Each 0.1 s step runs
//   1. features       the 6-channel raster of the history buffer (the code training uses)
//   2. network        tau^ [T, 3], ego heatmap [T, 448, 448], agent occupancy [T, 224, 224]
//   3. non-drivable   the drivable area and static objects around the ego, and the
//                     predicted occupancy, on the collision grid (eq. 1's three terms)
//   4. collision map  O^[t] = W(psi^_t) * O_nd[t], the per-timestep group convolution (eq. 2)
//   5. points         S_o collision points nearest tau^_t, S_h heatmap peaks
//   6. post-solver    Ipopt on eq. 3-5 (fallback: braking along tau^, named in the step record);
//                     then hoplan's rules, each an option, all off = the paper's planner:
//                     the route's lane as the reference when the solution leaves the road,
//                     the IDM's speed when the solution is slower, the lead followed; and
//                     a solution still in collision (the map's static part, or a tracked
//                     object) is driven to a stop short of its first colliding knot, named
//   7. trajectory     the solution in the global frame, resampled to 0.1 s over 8 s
// each one call, timed per step (sim::PlannerStepReport).
//
// The collision grid reaches 120 m ahead of the rear axle (the raster's forward half is
// 56 m, and at 15 m/s an 8 s plan runs 120 m): 0.5 m/px like the raster, 280 x 224 px
// from 20 m behind the rear axle. The network's occupancy fills the part it sees; beyond
// it only the map and the static objects count.
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "host/collision/collision_map.h"
#include "host/features/raster_features.h"
#include "host/nn/network.h"
#include "host/ops/collision_ops.h"
#include "host/drive/route_path.h"
#include "host/report/png.h"
#include "host/sim/planner.h"
#include "host/solver/post_solver.h"
#include "host/planners/lane_change_gap.h"
#include "host/planners/speed_choice.h"

namespace hoplan::planners {

// The collision map's grid (see above).
inline constexpr kernels::GridSpec kCollisionGrid{280, 224, 0.5, 50.0, 0.0};

// The check of the final plan against the tracked objects as they are seen now, each
// moved at its constant velocity to the knot's time: the first knot k in 1..horizon whose
// ego footprint, grown by `front` metres ahead and `side` metres each side, overlaps an
// object that reaches past the ego's rear bumper, at the knot and now (a car closing from
// behind is not met by braking). Knots are in the ego frame of `ego` (rear axle), dt apart
// from knots[0] = now.
// Whether an object (its box's corners and centre) is behind an ego whose rear axle is at
// `ego`: wholly behind its rear bumper, or its centre behind the rear bumper and in line
// with the ego (within its half-width: a car closing from behind, or driving through an ego
// that fell behind the log's expert). Braking does not avoid such an object, so neither the
// tracked occupancy, the object check nor the speed choice considers it. Not by the centre
// alone: a long vehicle beside the ego, its centre behind but its front alongside, is met
// by steering back in front of it (fresh2 9a0cad50: the ego passed a stopped 11.5 m vehicle
// and turned back into its front corner, which no check saw).
bool behind(const scene::Pose& ego, const std::array<scene::Point, 4>& corners, scene::Point center);
bool behind_ego(const scene::Pose& ego, const scene::TrackedObject& o);

// The tracked objects less the agents whose box overlaps the ego's footprint now (into
// `out`, which keeps its storage). In a replayed log such an agent is one the expert was
// ahead of, passing through a slower ego: no speed or path undoes it, and read as a lead or
// an obstacle ahead it stops the ego where the log's traffic then runs into it.
void agents_clear_of_ego(const scene::Pose& ego, std::span<const scene::TrackedObject> objects, std::vector<scene::TrackedObject>& out);

struct ObjectCheck {
  double front = 0.5, side = 0.2;  // metres
  int horizon = 8;                 // knots (4 s at 0.5 s): constant velocity is a guess beyond
  // Pedestrians are met along their whole way to the knot's time (where they are now, every
  // 0.5 s, and at t), not only where constant velocity puts them at t: a pedestrian
  // crossing ahead is waited for until it has crossed, instead of stopping short of where
  // it is guessed to be later (past where it stands now). fresh2 8d261c2f: the ego braked
  // "to stop 7 m along" with the pedestrian 5.4 m ahead, and reached it. Not bicycles: one
  // riding ahead along the ego's path left a trail the ego stopped behind for good (tune3
  // 54ce4313, progress 1.0 -> 0.37); they are followed as leads.
  bool pedestrian_swept = true;
};
std::optional<std::size_t> first_object_contact(const scene::Pose& ego, const std::vector<solver::State>& knots,
                                                std::span<const scene::TrackedObject> objects, double dt,
                                                const ObjectCheck& check = {});
// Where along the knots' path, between knots hit - 1 and hit (a contact of
// first_object_contact), the check's footprint first meets a pedestrian (along its way, as
// the check sweeps it) as it is at knot hit's time: searched in 0.1 m steps;
// the knot's own arc when none does (the contact is a vehicle's or an object's). For a
// pedestrian the stop goes short of there, not of the knot, which lies up to a knot's
// spacing (v x 0.5 s) into it. For vehicles the stop stays short of the knot: placed as
// precisely, it held the ego for good beside a parked car its turning path pointed at
// (tune3 54ce4313, progress 1.0 -> 0.36).
double first_contact_arc(const scene::Pose& ego, const std::vector<solver::State>& knots, std::size_t hit,
                         std::span<const scene::TrackedObject> objects, double dt, const ObjectCheck& check = {});

// The first contact of the ego as nuPlan's controller moves it along a plan (sim::roll_out:
// the LQR tracker and the bicycle model's lags, the plan held) with a tracked object ahead
// moved at constant velocity, while the ego still moves faster than nuPlan's stopped-ego
// speed (0.05 m/s: a collision of a stopped ego is never at fault). The plan's own knots
// stop short where the rollout, which brakes later and leaves a slow tail below 0.2 m/s,
// goes on into a stopped car. `check` gives the margins and the horizon (its knots' time).
struct TrackedContact {
  int step = 0;       // rollout step (0.1 s each, from 1)
  double arc = 0.0;   // m the rolled-out ego has travelled by then
  double stop = 0.0;  // m it travels in the whole rollout
};
std::optional<TrackedContact> tracked_contact(const scene::EgoState& ego, const sim::Trajectory& plan,
                                              std::span<const scene::TrackedObject> objects, double knot_dt, const ObjectCheck& check = {});

// The lead on a plan's path: the nearest vehicle or bicycle ahead of the ego whose centre
// lies on the knots' polyline (laterally within the two half widths plus `lateral_margin`,
// at most `beyond` metres past its end) and heads along it (within `max_heading`). Its
// centre's arc on the polyline now, its speed along it, half its length; ego frame of `ego`.
struct LeadRule {
  double lateral_margin = 0.3, beyond = 30.0, max_heading = 0.8;  // m, m, rad
};
struct PathLead {
  double arc = 0.0, speed = 0.0, half_length = 0.0;
  std::size_t object = 0;  // index into the objects
};
std::optional<PathLead> lead_on_plan(const scene::Pose& ego, const std::vector<solver::State>& knots,
                                     std::span<const scene::TrackedObject> objects, const LeadRule& rule = {});

// The plan's path driven behind `lead` as nuPlan's IDM drives (idm_acceleration every 0.1 s,
// towards idm.target_velocity on a free road,
// the lead going on along the path at its speed; the acceleration from a0 changes at most
// max_jerk), and never ahead of the plan itself: at each time the nearer of the two.
// Following a moving lead this way keeps one consistent plan from step to step, where a
// stop short of where the plan meets it brakes, frees the plan and brakes again.
solver::Trajectory follow_lead(const solver::Trajectory& plan, const PathLead& lead, const drive::IdmParameters& idm, double dt, double a0 = 0.0,
                               double max_jerk = INFINITY);

struct HoplanPlannerConfig {
  sim::PlannerSettings settings;
  std::optional<std::uint32_t> random_seed;  // random weights instead of a file (pipeline tests)
  collision::CollisionMapConfig collision = collision_config();
  solver::Weights weights;
  solver::SolverOptions solver;
  // Predicted occupancy at or above this counts as occupied (1), below as free (0); 0
  // keeps the network's probabilities as they are.
  float occupancy_cut = 0.0f;
  // The final plan also checked against the tracked objects moved at constant velocity
  // (first_object_contact); off: the paper's planner, where only the predicted occupancy
  // in the collision map keeps the plan off other agents.
  bool object_check = true;
  ObjectCheck object_check_config;
  // The final plan also rolled out through nuPlan's controller (tracked_contact): where the
  // rollout meets a tracked object while still moving, the stop is moved back by what the
  // rollout runs past the plan's stop. On since 2026-12-25 (docs/planner.md, fourth round):
  // with the object checks' new "behind" and the pedestrian sweep it took the creep into a
  // stopped long vehicle (fresh2 9a0cad50) and scored +0.5 / +0.3 in CLS-NR / CLS-R on
  // tune3; on tune5, with the rules of 2026-12-24, it had fixed three TTC failures and
  // caused a collision and a TTC failure (third round).
  bool tracked_check = true;
  // nuPlan's time-to-collision test on the plan's own next states (ttc_guard): where the
  // ego, at the state the plan gives it within ttc_horizon, would see a TTC at or under
  // ttc_bound (metrics::frame_time_to_collision, the metric's own, with the objects moved
  // there at constant velocity), the plan brakes. The metric projects the ego straight
  // along its heading, so in a turn it meets what the plan's curved path passes by: the
  // object check does not see it. Off: on tune-turns it lifted CLS-NR and CLS-R by 6 points,
  // on tune3 it lost in all three challenges (docs/planner.md, "The TTC guard").
  bool ttc_guard = false;
  double ttc_horizon = 1.0;  // s of the plan checked
  double ttc_bound = 1.1;    // s: the metric's 0.95 and a margin
  // The tracked agents ahead, moved at constant velocity, drawn into the occupancy beside
  // the network's prediction (tracked_agent_scene): the solver then slows for a lead it can
  // see, where a blurred prediction alone leaves it to the stop check. Off: the paper's.
  bool tracked_occupancy = true;
  // The solution's speed along its path behind the lead on it (lead_on_plan, follow_lead),
  // before the checks. Off: the paper's.
  bool follow_leads = true;
  LeadRule lead_rule;
  // The IDM of the rules above (the lead, the IDM's speed, the speed choice): nuPlan's IDM
  // planner's but for a 2 m gap at a standstill instead of 1 m. nuPlan's tracker carries a
  // stopping ego ~0.5-1 m past its plan's stop (tracked_contact), and 1 m left slow creeps
  // into stopped cars (tune5: 85.70 -> 88.14 CLS-NR, at-fault collisions 5 -> 3).
  drive::IdmParameters idm = [] {
    drive::IdmParameters p;
    p.min_gap = 2.0;
    return p;
  }();
  double follow_jerk = INFINITY;  // m/s^3 (option follow_jerk, 0 = none)
  // The stop's jerk limit, m/s^3: below nuPlan's comfort bound (4.13), so the switch from a
  // plan to a stop does not by itself fail ego_is_comfortable (option stop_jerk, 0 = none).
  double stop_jerk = 3.0;
  // The plan's path driven at the best of a few speeds, scored against the tracked objects
  // at constant velocity with nuPlan's criteria (speed_choice.h): yields to what crosses
  // the path and keeps a TTC margin behind a lead, before the stop checks. Off: the paper's.
  bool speed_choice = true;
  SpeedChoiceConfig speed_choice_config;
  // With the speed choice, the plan's path moved sideways (speed_choice_config.offsets) when
  // the plan meets a tracked object: a car alongside or a parked car a little into the lane
  // is passed with a nudge where braking alone meets it. Each sideways path must keep the
  // road (the map check). Off (the default): speeds only. Tuned on tune5 (+3 CLS-NR with
  // drop_overlapping), it did not carry to the judging suites: judge10 CLS-NR -0.5, and on
  // judge-q2 the two together made two scenarios collide that are clean without them.
  bool lateral_choice = false;
  // The rules (tracked occupancy, IDM, lead, speed choice, object check) see the agents
  // clear of the ego (agents_clear_of_ego); off (the default): all of them. The network sees
  // all. Off for the same reason as lateral_choice.
  bool drop_overlapping = false;
  // At the steps that get a picture (set_step_pictures), every post-solver problem of the
  // step is also written beside it as step_<i>_solve_<j>.json (hoplan solve's format), for
  // `hoplan solve` and `bench_solver --problem-dir`.
  bool step_problems = false;
  // A solution that leaves the drivable area is solved again along the route's lane
  // (snap_to_path at tau^'s progress) and kept if it collides later or not at all: tau^
  // cuts or misses turns the heatmap takes. Off: the paper's (the stop check alone).
  bool route_reference = true;
  // After the speed rules, a plan whose path meets a tracked object ahead (the object check)
  // is solved again along the route's lane, the speed rules run on it, and it is kept if it
  // meets nothing and gets further than the stop check would let the first, or meets the
  // object later, and keeps the road as well: tau^ of a slow ego drifts towards the kerb
  // (where the training world parks its cars) and the stop check then holds the ego beside
  // a car its lane may pass (docs/planner.md, rule 6). Off (the default): the stop check
  // alone. Tuned on tune3 (+1.9 OLS, +0.07 CLS-NR and CLS-R), it did not carry to judge10:
  // OLS +0.5, CLS-NR +0.01, CLS-R -0.4, with one new at-fault collision (a plan kept for
  // meeting a car later brought the ego closer to it).
  bool lane_past_objects = false;
  // A solution that leaves the ego's lane while a vehicle in the lane it enters is beside
  // the ego or closing from behind (lane_change_gap.h) is solved again along the ego's lane
  // (snap_to_path at tau^'s progress): the rules after it look only ahead. Off: the paper's.
  bool lane_change_gap = true;
  LaneChangeGapRule lane_change_gap_rule;
  // A slow ego across the line into the next lane, with a vehicle there alongside or coming
  // (lane_change_gap_rule.straddle_*), stops until it has passed. Off: the rules above only.
  bool straddle_stop = true;
  // A solution whose 8 s path is more than idm_speed_margin metres shorter than the IDM
  // would drive along the route's lane (leads, red lights, the speed limit) is driven at the
  // IDM's speed along its own path, then the lane (retime_along): hoplan's addition, as the
  // shipped network drives slower than the expert. Off: the paper's (the network's speed).
  bool idm_speed = true;
  double idm_speed_margin = 1.0;  // m
  // The IDM's target speed is also capped by the curves of the route's lane ahead
  // (drive::curve_speed_limit: curve_lat_accel m/s^2 in each curve, braking at curve_decel
  // m/s^2 to it, over 80 m), and a plan faster than the ego may go for them is driven at
  // that IDM's speed (retime_along). The synthetic world's expert takes curves the same way
  // at 2.3 m/s^2; 2.6 was chosen on tune-turns (docs/planner.md). Off: the speed limit only.
  bool curve_speed = true;
  double curve_lat_accel = 2.6, curve_decel = 1.0;
  // The stop check against the map reads the agents' occupancy too (the paper's O_nd, all
  // of it); off: only the route and the static objects, the agents left to the object check.
  bool map_check_agents = false;
  // Off: no step 6 at all, the network's tau^ is the plan as it comes (no post-solver, no
  // rule, no stop check): the rows of the paper's Table 1 before "+ post-solver".
  bool post_solver = true;
  static collision::CollisionMapConfig collision_config();
};

// The planner's FeatureInput from the simulation's history buffer: the current frame
// (ego, objects, lights) and the objects of 0.5, 1.0, 1.5 and 2.0 s ago, as
// features::feature_input takes them from a scenario. Frames are kept in `storage`.
features::FeatureInput history_feature_input(const sim::PlannerInput& in, std::span<const scene::MapId> route,
                                             std::vector<scene::Frame>& storage);
// The same into `out`, the frames assigned over those in `storage` (no allocation once
// their lists are large enough).
void history_feature_input(const sim::PlannerInput& in, std::span<const scene::MapId> route, std::vector<scene::Frame>& storage,
                           features::FeatureInput& out);

// Step 3's map terms in the ego frame, clipped to the grid. Drivable for the post-solver
// is the route as the raster's route channel draws it (its roadblocks, which in nuPlan
// hold the lanes of one direction, and its connectors' lane connectors whose light is not
// red), plus the lane or connector the ego is in: so oncoming lanes, turns off the route
// and red connectors are non-drivable, and the collision map keeps the plan out of them
// (the map's whole DRIVABLE_AREA would let it swerve into oncoming traffic). Static
// objects: every tracked object that is not a vehicle, pedestrian or bicycle.
void drivable_scene(const scene::Map& map, const features::FeatureInput& in, const kernels::GridSpec& grid, kernels::RasterScene& out);
void static_object_scene(std::span<const scene::TrackedObject> objects, const scene::Pose& ego, const kernels::GridSpec& grid,
                         kernels::RasterScene& out);

// The tracked agents (vehicles, pedestrians, bicycles) not behind the ego, each moved at
// its constant velocity to t = dt, 2 dt, ..., steps dt, as boxes in channel t (ego frame).
void tracked_agent_scene(std::span<const scene::TrackedObject> objects, const scene::Pose& ego, const kernels::GridSpec& grid, int steps,
                         double dt, kernels::RasterScene& out);

// Copies `src` [1, T, H, W] on `src_grid` into `dst` [1, T, dst rows, dst cols] on
// `dst_grid` (same resolution, offsets a whole number of pixels); zero where src sees nothing.
void place_on_grid(const Tensor& src, const kernels::GridSpec& src_grid, const kernels::GridSpec& dst_grid, Tensor& dst);

// tau^ from the trajectory head's [1, T * 3, 1, 1] output (into `tau`: reuses its storage).
void decode_trajectory(const Tensor& trajectory, std::vector<solver::State>& tau);

// tau^ itself as a plan (post_solver=0): the ego's state now, then tau^'s knots, each
// knot's speed its distance from the one before over dt.
solver::Trajectory tau_as_plan(const scene::EgoState& ego, const std::vector<solver::State>& tau, double dt);

// A solution (knots at dt, ego frame at t0) as a global trajectory from `now`, sampled
// every `sample_s`: positions by cubic Hermite interpolation (tangents v (cos psi, sin psi)),
// headings linearly through the unwrapped angle.
sim::Trajectory to_global_trajectory(const scene::Pose& ego, std::int64_t now_us, const solver::Trajectory& t, double dt,
                                     double sample_s = 0.1);

// The plan's path driven to a stop `stop_arc` metres along it, knots every dt from the
// plan's first state: the acceleration goes from a0 to the gentlest deceleration that stops
// in time (at most `max_decel`; a stop closer than that allows overshoots) at `max_jerk`
// (infinite: a constant deceleration from the start, v0^2 / (2 stop_arc)).
solver::Trajectory stop_along(const solver::Trajectory& plan, double stop_arc, double max_decel, double dt, double a0 = 0.0,
                              double max_jerk = INFINITY);

// A plan's path at the IDM's arcs and speeds (prof, knots dt apart like the plan's): knot k
// at arc prof.arc[k] on the plan's polyline, or, beyond its end, on along `lane` from where
// the plan's end projects onto it; ego frame of `ego`.
solver::Trajectory retime_along(const solver::Trajectory& plan, const scene::Path& lane, const scene::Pose& ego, const drive::IdmProfile& prof,
                                double dt);

// tau^'s knots moved onto a path: knot k at arc s0 + (tau^'s polyline length from the
// ego to knot k), with the path's heading there and tau^'s speed; ego frame of `ego`
// (s0: the ego's arc on the path). Past the path's end, its end.
std::vector<solver::State> snap_to_path(const scene::Path& path, double s0, const scene::Pose& ego, const std::vector<solver::State>& tau);

class HoplanPlanner : public sim::Planner {
 public:
  explicit HoplanPlanner(HoplanPlannerConfig config);
  // On GL its context is made current first, so that its buffers die in it.
  ~HoplanPlanner() override;
  std::string name() const override { return "hoplan"; }
  void initialize(const sim::PlannerInitialization& init) override;
  sim::Trajectory compute_trajectory(const sim::PlannerInput& input) override;
  const sim::PlannerStepReport* last_step_report() const override { return &report_; }
  void set_step_pictures(const std::string& dir, int every) override {
    picture_dir_ = dir;
    picture_every_ = every;
  }
  // The last step as the paper draws it (report::planner_step_picture).
  report::RgbImage step_picture() const;

  // The last step's intermediate results, for pictures and tests.
  struct StepState {
    Tensor raster;                   // [1, 6, 224, 224]
    std::vector<solver::State> tau;  // tau^
    // On the collision grid (CPU; on GL they are drawn and placed on the device and these
    // stay as they were: collision_ops' resident inputs hold them)
    Tensor agent, statics, drivable;
    Tensor tracked;                  // the tracked agents at constant velocity [1, T, H, W]
    collision::CollisionMap map;
    solver::Problem problem;
    solver::Result result;
  };
  const StepState& last_step() const { return step_; }
  // The map's static part, max(static objects, 1 - drivable), that the stop check read
  // (without map_check_agents; on GL it came back with the points).
  const Tensor& static_map() const { return static_nd_; }
  // On a GL device the collision maps (O_nd, W, O^) stay on the GPU and only the points come
  // back, except at picture steps and where the stop check reads O_nd (map_check_agents).
  // A caller that reads last_step().map itself keeps them on the host every step.
  void keep_maps_on_host(bool on) { maps_on_host_ = on; }
  const nn::NetworkOutputs& last_outputs() const { return *outputs_; }
  // Called as each stage of compute_trajectory ends, with the stage's name (the step
  // record's), after its time is taken: lets a test attribute heap allocations per stage.
  void set_stage_observer(std::function<void(const char* stage)> observer) { stage_observer_ = std::move(observer); }
  const HoplanPlannerConfig& config() const { return config_; }
  const ops::ComputeDevice& device() const { return device_; }

 private:
  // Step 6 on a reference: fills step_.problem and step_.result; the fallback's reason, or
  // empty when the solver solved it.
  // `map_points` false: the reference alone, without the collision and heatmap points.
  std::string solve_along(const std::vector<solver::State>& reference, const scene::EgoState& ego, double speed_bound, bool map_points = true);
  // The ego's arc on the route's lane path (route_), planned again as it leaves it; nullopt
  // when the ego is on no lane.
  std::optional<double> route_arc(const scene::Map& map, const scene::Pose& ego);
  // The first knot (1..T) at which the current solution collides with the map (its static
  // part, or all of O_nd with map_check_agents); 0: none.
  std::size_t map_hit() const;
  // The same for any knots, checking the first `last` of them.
  std::size_t map_hit(const std::vector<solver::State>& knots, std::size_t last = SIZE_MAX) const;
  // hoplan's rules on the current solution, in the order they run; each returns what it
  // did for the step record (empty: nothing). solve_on_lane: a solution off the drivable
  // area solved again along the route's lane (route_reference); drive_at_idm_speed: a
  // solution slower than the IDM on the lane retimed to it (idm_speed); follow_the_lead: its
  // speed behind the lead on its path (follow_leads); stop_short_of_collision: the stop
  // checks (map, tracked objects).
  std::string solve_on_lane(const scene::EgoState& ego, double speed_bound, double lane_arc);
  // lane_past_objects: the route's lane when it passes what the plan meets.
  std::string pass_along_the_lane(const sim::PlannerInput& in, double speed_bound, double lane_arc);
  // The longitudinal rules (IDM speed, the lead, the speed choice) on the plan: notes.
  void apply_speed_rules(const sim::PlannerInput& in, double speed_bound, const std::optional<double>& lane_arc,
                         std::vector<std::string>& notes);
  // keep_lane_for_traffic: a solution (or the failed solve's fallback, then cleared when the
  // lane's solve stands in for it) that leaves the ego's lane with a vehicle in the way
  // there, or within the hold of a refusal to that side, solved again along the lane.
  std::string keep_lane_for_traffic(const sim::PlannerInput& in, double speed_bound, double lane_arc, std::string& fallback);
  // Both solve again along the route's lane (snap_to_path at tau^'s progress; with
  // `map_points`, as solve_along's, on a collision map of its own), the first solve set
  // aside; `failed` is solve_along's answer. restore puts the first back.
  struct FirstSolve {
    solver::Problem problem;
    solver::Result result;
    bool own_map = false;  // its map is in spare_map_ (the lane's solve built its own)
  };
  FirstSolve solve_on_lane_aside(const scene::EgoState& ego, double speed_bound, double lane_arc, bool map_points, std::string& failed);
  void restore(FirstSolve&& first);
  std::string drive_at_idm_speed(const sim::PlannerInput& in, double speed_bound, double lane_arc);
  void follow_the_lead(const sim::PlannerInput& in, double speed_bound);
  std::string choose_the_speed(const sim::PlannerInput& in, double speed_bound);
  std::string stop_short_of_collision(const sim::PlannerInput& in);
  std::string stop_short_of_tracked_contact(const sim::PlannerInput& in);
  std::string stop_while_straddling(const sim::PlannerInput& in, double lane_arc);
  std::string keep_time_to_collision(const sim::PlannerInput& in);

  HoplanPlannerConfig config_;
  ops::ComputeDevice device_;
  features::FeatureBuilder features_;
  nn::Network network_;
  ops::RasterOp raster_;
  ops::CollisionOps collision_ops_;
  sim::PlannerInitialization init_;
  std::vector<scene::Frame> frames_;
  features::FeatureInput fin_;
  kernels::RasterScene scene_;
  // GL: the non-drivable map's rasters, staged in raster_ with the features' (one upload
  // before the network) and drawn after it: their indices in the batch.
  struct StagedPlanes {
    std::size_t tracked = 0, drivable = 0, statics = 0;
  } staged_;
  const nn::NetworkOutputs* outputs_ = nullptr;
  StepState step_;
  collision::CollisionMap spare_map_;  // the first solve's map while the lane's is tried
  Tensor static_nd_;                   // the map's static part for the stop check
  Tensor no_agents_;                   // zeros: the agent term of that merge
  drive::RouteFollower route_;
  PreviousChoice previous_choice_;  // the speed choice at the step before
  std::int64_t plan_contact_us_ = 0;  // when the plan last met a tracked object
  LaneRefusal lane_refusal_;  // the last lane change refused for traffic (the hold's clock)
  std::vector<scene::TrackedObject> others_;  // the agents the rules see this step
  std::vector<scene::TrackedObject> ttc_objects_;  // others_ moved to a plan state's time (the TTC guard)
  sim::PlannerStepReport report_;
  std::string picture_dir_;
  int picture_every_ = 0;
  bool picture_step_ = false;                   // this step gets a picture
  bool maps_on_host_ = false;                   // keep_maps_on_host
  bool read_maps() const { return maps_on_host_ || picture_step_ || config_.map_check_agents; }
  // Steps 4-5 on `reference` into step_.map: from the host tensors (CPU) or from what the
  // step left on the device (GL).
  void build_map(const std::vector<solver::State>& reference);
  Shape agent_shape_{};  // this step's agent term [1, T, H, W] on the collision grid
  std::vector<solver::Problem> step_problems_;  // its solves' problems (step_problems)
  std::function<void(const char*)> stage_observer_;
};

// One KEY=VALUE override of the config (PlannerSettings::options): the solver weights
// (imitation, heading, jerk, curvature, curvature_rate, acceleration, lateral_accel,
// collision, heatmap, sigma_collision, sigma_heatmap), collision_points (S_o),
// heatmap_points (S_h), collision_threshold, occupancy_cut, time_limit (s), object_check, tracked_occupancy, follow_leads, route_reference, lane_past_objects, lane_change_gap, idm_speed, speed_choice, lateral_choice, drop_overlapping, step_problems, tracked_check, pedestrian_swept, straddle_stop, ttc_guard and map_check_agents (0 or 1), ttc_horizon and ttc_bound (s), object_horizon (knots), object_front and
// object_side (m), idm_headway (s), idm_min_gap and idm_speed_margin (m), follow_jerk and stop_jerk (m/s^3, 0 = unlimited),
// lane_gap_time, lane_gap_hold, straddle_time (s), lane_gap_near and lane_gap_crossing (m), straddle_speed and
// straddle_closing (m/s; LaneChangeGapRule), random_weights (a seed:
// the preset's network with random weights instead of a file, for timing presets that ship none). An unknown key
// or a value that is not a finite number in range throws, naming both.
void apply_planner_option(HoplanPlannerConfig& config, const std::string& option);
std::unique_ptr<sim::Planner> make_hoplan(const sim::PlannerSettings& settings);

}  // namespace hoplan::planners
