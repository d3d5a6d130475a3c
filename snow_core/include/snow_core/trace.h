#pragma once
/// @file trace.h
/// @brief What a stage records besides its stats: the trace of its packages (Trace, kept by
/// a TraceRecorder when asked for) and the log of its level-set updates (UpdateRecord).

#include <openvdb/openvdb.h>

#include <cstdint>
#include <utility>
#include <vector>

namespace snow {

using Vec3d = openvdb::math::Vec3d;

/// What a stage run with trace=true records.
struct Trace {
  std::vector<Vec3d> deposits;           ///< impact points of buffered deposits
  std::vector<double> depositVolumes;    ///< volume each gained on the level set
  std::vector<Vec3d> slidePaths;         ///< successive slide package positions
  std::vector<uint32_t> slidePathIds;    ///< package id per slide path point
  std::vector<Vec3d> left;               ///< where packages left the domain
  std::vector<Vec3d> discards;           ///< where volume was discarded
  std::vector<double> discardVolumes;    ///< volume discarded there
  std::vector<Vec3d> packs;              ///< where squeezed rests were packed (StageStats::packed)
  std::vector<double> packVolumes;       ///< volume packed there
  std::vector<Vec3d> avalanches;         ///< where the repose relaxation took snow off
  std::vector<double> avalancheVolumes;  ///< volume taken off there (re-emitted)
  void clear() { *this = Trace(); }
};

/// One level-set update, for the benchmark: cost against snow added.
struct UpdateRecord {
  uint64_t collisions = 0, writtenVoxels = 0, renormalizedVoxels = 0, packagesSoFar = 0;
  double writeSeconds = 0, renormSeconds = 0, gained = 0;
};

/// Keeps a Trace when on and drops every record when off, so the stage records
/// unconditionally.
class TraceRecorder {
 public:
  explicit TraceRecorder(bool on) : on_(on) {}
  bool on() const { return on_; }

  void deposit(const Vec3d& at, double gained) { add(t_.deposits, at, t_.depositVolumes, gained); }
  void slidePath(const std::vector<Vec3d>& path, uint32_t id) {
    if (!on_) return;
    for (const Vec3d& x : path) {
      t_.slidePaths.push_back(x);
      t_.slidePathIds.push_back(id);
    }
  }
  void left(const Vec3d& at) {
    if (on_) t_.left.push_back(at);
  }
  void discard(const Vec3d& at, double volume) { add(t_.discards, at, t_.discardVolumes, volume); }
  void pack(const Vec3d& at, double volume) { add(t_.packs, at, t_.packVolumes, volume); }
  void avalanche(const Vec3d& at, double volume) {
    add(t_.avalanches, at, t_.avalancheVolumes, volume);
  }

  const Trace& trace() const { return t_; }
  Trace release() { return std::move(t_); }

 private:
  void add(std::vector<Vec3d>& points, const Vec3d& at, std::vector<double>& volumes, double v) {
    if (!on_) return;
    points.push_back(at);
    volumes.push_back(v);
  }
  bool on_;
  Trace t_;
};

}  // namespace snow
