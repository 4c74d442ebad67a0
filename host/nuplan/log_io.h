#pragma once
// nuPlan logs: one SQLite .db per log with nuPlan's tables (docs/scenario-world.md). The
// reader indexes the lidar_pc clock (20 Hz) once and reads frames on demand, so a
// 20-minute log costs only what a scenario needs.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "host/nuplan/sqlite.h"
#include "host/scene/scenario.h"

namespace hoplan::nuplan {

struct LogInfo {
  std::string token;
  std::string vehicle_name;
  std::string date;
  std::int64_t timestamp_us = 0;
  std::string logfile;
  std::string location;     // e.g. las_vegas
  std::string map_version;  // the map name, e.g. us-nv-las-vegas-strip
};

struct SceneRecord {
  std::string token;
  std::string name;
  std::string goal_ego_pose_token;  // empty if NULL
  std::optional<scene::Pose> goal;  // empty if the token names no ego_pose (an invalid goal)
  std::vector<scene::MapId> roadblock_ids;
};

struct TagRecord {
  int frame = 0;  // index into LogReader::clock()
  std::string type;
  std::string agent_track_token;
};

struct ClockEntry {
  std::string token;
  std::int64_t timestamp_us = 0;
  int scene = -1;  // index into scenes(), -1 if the lidar_pc has no scene
};

class LogReader {
 public:
  explicit LogReader(const std::string& db_path);
  const std::string& path() const { return db_.path(); }
  const LogInfo& info() const { return info_; }
  const std::vector<ClockEntry>& clock() const { return clock_; }  // sorted by timestamp
  const std::vector<SceneRecord>& scenes() const { return scenes_; }
  const std::vector<TagRecord>& tags() const { return tags_; }
  // Frames (ego, tracked objects, traffic lights) for clock indices [begin, end) every `step`.
  std::vector<scene::Frame> read_frames(int begin, int end, int step) const;
  scene::Frame read_frame(int index) const;

 private:
  scene::EgoState read_ego(const std::string& ego_pose_token, std::int64_t timestamp, const std::string& where) const;

  Database db_;
  LogInfo info_;
  std::vector<ClockEntry> clock_;
  std::vector<std::string> ego_pose_token_;  // per clock entry
  std::vector<SceneRecord> scenes_;
  std::vector<TagRecord> tags_;
};

// A whole log in memory, as the synthetic world produces it.
struct LogContent {
  LogInfo info;
  std::vector<scene::Frame> frames;  // 20 Hz; frame tokens and track tokens filled
  struct Scene {
    std::string token, name;
    int first_frame = 0;  // frames [first_frame, next scene's first_frame)
    std::string goal_frame_token;  // the ego_pose token of the goal: that of this frame
    int goal_frame = -1;
    std::vector<scene::MapId> roadblock_ids;
  };
  std::vector<Scene> scenes;
  struct Tag {
    int frame = 0;
    std::string type;
    std::string token;
    std::string agent_track_token;
  };
  std::vector<Tag> tags;
};

// Writes the log with nuPlan's schema (the tables the devkit reads). Deterministic.
void write_log(const std::string& db_path, const LogContent& log);

// yaw from a quaternion (rotation about z), as pyquaternion's yaw_pitch_roll[0].
double quaternion_yaw(double qw, double qx, double qy, double qz);

}  // namespace hoplan::nuplan
