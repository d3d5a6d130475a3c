#pragma once
/// @file flakes.h
/// @brief Falling snowflakes for animation (Hinks 2006 §3.3.3, §3.4.1, §4.4): a fixed number
/// of flakes advanced frame by frame through a (possibly new each frame) wind, over a frozen
/// snow scene. Flakes deposit nothing.
/// @details Every flake is a snow::Flyer moved by the one movement model of motion.h
/// (flightTimeStep + flightStep, eq. 3.3-3.10 as corrected there), with its own
/// radius r = r(T) (1 + s), s uniform in [-spread, spread] around the eq. 3.1 mean, and its own
/// density rho = C / r (eq. 3.2, C_dry below -1 C, C_wet from -1 C up). It rotates by
/// theta += omega dt (eq. 3.10) about a random axis, and carries a template mesh index.
///
/// Collisions see the union over objects of the snow level sets (snow union solid). A flake
/// whose step ends inside (phi < 0) or crosses the level set, or that leaves the domain box,
/// is removed and a new flake is spawned on the source rectangle, so the count is constant and
/// no stored flake position is ever inside the snow. Steps obey eq. 3.18 (at most
/// d_max = 0.9 * 2 * beta, beta = (halfWidth - 1) voxels), and a step ending near the surface is
/// also checked at half-voxel spacing along its segment, so a flake cannot cross a thin solid
/// unseen.
///
/// Randomness: the flake in slot i draws, in frame k, from the stream Rng(seed, kFrameStream
/// + k, i) (initial placement from Rng(seed, kInitStream, i)), so results do not depend on the
/// thread count. Usage:
/// @code
///   FlakeParams p;  p.temperature = -3;  p.sourceOrigin = {-5, -5, 6};  ...
///   FlakeSystem flakes = FlakeSystem::fromFile("stage_0004/snow.vdb", p, 10000, 1);
///   for (int k = 0; k < 300; ++k) flakes.stepFrame(windOfFrame(k), 1.0 / 30.0);
/// @endcode

#include <openvdb/openvdb.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "snow_core/field.h"
#include "snow_core/motion.h"
#include "snow_core/wind.h"

namespace snow {

/// Parameters of a snowflake animation (defaults as snowProperties' defaults).
struct FlakeParams {
  double temperature = -3.0;  ///< [C], <= 0 is typical; any finite value is accepted
  std::array<double, 3> gravity{0.0, 0.0, -9.81};
  double airDensity = 1.29;                           ///< rho_air [kg/m^3]
  std::array<double, 3> sourceOrigin{0.0, 0.0, 0.0};  ///< spawn rectangle origin + a u + b v
  std::array<double, 3> sourceU{1.0, 0.0, 0.0};
  std::array<double, 3> sourceV{0.0, 1.0, 0.0};
  /// Flakes outside [domainMin, domainMax] are respawned. Default: the bounding box of the
  /// level sets and the source rectangle, 1 m above the source.
  std::optional<std::array<double, 3>> domainMin, domainMax;
  double radiusSpread = 0.5;         ///< relative spread of the flake radius around eq. 3.1
  double liftRadiusMax = 0.2;        ///< R of eq. 3.6 drawn in [0, this] [m]
  bool turbulentDispersion = false;  ///< random walk from the wind's k (motion.h)
  /// Start with the flakes spread over the column below the source rectangle (down to the
  /// first surface or the domain's bottom, along gravity) instead of all on the rectangle, so
  /// frame 0 already shows falling snow.
  bool prefill = true;
  /// New flakes start at rest instead of falling at terminal speed in the local wind.
  bool startAtRest = false;
  int templates = 256;            ///< template meshes to pick from: ids in [0, templates)
  int threads = 0;                ///< 0: all cores
  int maxStepsPerFrame = 100000;  ///< safety bound per flake and frame

  /// @throw std::invalid_argument naming the parameter and the accepted range.
  void validate() const;
};

/// Counters since construction.
struct FlakeCounters {
  uint64_t frames = 0;     ///< frames stepped
  uint64_t hits = 0;       ///< flakes removed because they reached the snow level set
  uint64_t left = 0;       ///< flakes removed because they left the domain
  uint64_t respawned = 0;  ///< new flakes spawned on the source
  /// flakes that hit maxStepsPerFrame (then respawned), or that found no free point on the
  /// source when removed (then kept at their last position, at rest, for this frame)
  uint64_t stalled = 0;
  uint64_t steps = 0;  ///< movement-model steps taken (eq. 3.8 calls)
  double time = 0.0;   ///< simulated time [s]
};

/// One snowflake: the shared Flyer state plus what only flakes have.
struct Flake {
  Flyer f;
  double radius = 0.0;        ///< eq. 3.1 radius with spread [m]
  double density = 0.0;       ///< eq. 3.2 with this radius [kg/m^3]
  Vec3d axis{0.0, 0.0, 1.0};  ///< rotation axis (unit)
  uint32_t templateId = 0;
  double phi = 0.0;  ///< union snow phi at f.x (> 0 always)
};

class FlakeSystem {
 public:
  static constexpr uint64_t kInitStream = 0xF1A4E0000000ULL;
  static constexpr uint64_t kFrameStream = 0xF1A4E1000000ULL;

  /// @a snow: the snow level sets (snow union solid) of every object, all with one uniform
  /// linear transform whose voxel centres are integer multiples of the voxel size (as Scene
  /// writes them) and one background (= half width x voxel size).
  /// @throw std::invalid_argument for no grids, mismatched grids, bad parameters, count 0, or a
  ///        source rectangle that lies inside the snow.
  FlakeSystem(std::vector<openvdb::FloatGrid::Ptr> snow, const FlakeParams& params, size_t count,
              uint64_t seed);

  /// Read every grid named snow_* of a Scene::save file (a stage's snow.vdb).
  /// @throw FileError if unreadable, std::invalid_argument if it holds no snow_* float grid.
  static FlakeSystem fromFile(const std::string& path, const FlakeParams& params, size_t count,
                              uint64_t seed);

  /// Advance every flake by @a dt seconds in @a wind (held for the frame), TBB-parallel.
  /// @throw std::invalid_argument if dt is not in (0, 60].
  void stepFrame(const Wind& wind, double dt);

  size_t size() const { return flakes_.size(); }
  const std::vector<Flake>& flakes() const { return flakes_; }
  const FlakeCounters& counters() const { return counters_; }
  const FlakeParams& params() const { return params_; }
  /// The shared model (temperature, gravity, rho_air, d_max); snowDensity is the eq. 3.2 value
  /// at the mean radius, each flake uses its own density.
  const MotionModel& model() const { return model_; }
  double meanRadius() const { return meanRadius_; }
  double voxelSize() const { return dx_; }
  double beta() const { return beta_; }
  Vec3d domainMin() const { return lo_; }
  Vec3d domainMax() const { return hi_; }
  /// Union snow phi (trilinear) at world points.
  std::vector<double> samplePhi(const std::vector<Vec3d>& p) const;
  /// Unit quaternion (w, x, y, z) of flake @a i: rotation by its angle about its axis.
  std::array<double, 4> orientation(size_t i) const;

 private:
  /// Place a new flake on the source (or, with @a fill, in the column below it) outside the
  /// snow and draw its properties. Returns false if no free point was found.
  bool spawn(Flake& fl, Rng& rng, UnionField& field, const Wind& wind, bool fill) const;
  MotionModel modelOf(const Flake& fl) const;
  void advance(Flake& fl, UnionField& field, const Wind& wind, double dt, Rng& rng,
               FlakeCounters& local) const;
  UnionField field() const;
  bool inDomain(const Vec3d& x) const;

  std::vector<openvdb::FloatGrid::Ptr> grids_;
  FlakeParams params_;
  uint64_t seed_;
  MotionModel model_;
  double meanRadius_ = 0.0, humidity_ = 0.0, dx_ = 0.0, beta_ = 0.0;
  Vec3d lo_{0.0}, hi_{0.0}, down_{0.0, 0.0, -1.0}, origin_{0.0}, u_{0.0}, v_{0.0};
  std::vector<Flake> flakes_;
  FlakeCounters counters_;
};

}  // namespace snow
