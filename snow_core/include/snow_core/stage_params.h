#pragma once
/// @file stage_params.h
/// @brief What one stage of snowfall takes and gives: StageParams and StageStats (stage.h).

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace snow {

/// Parameters of one stage; the coupler fills them from the case's snowProperties.
struct StageParams {
  double temperature = -3.0;  ///< [C], <= 0
  std::array<double, 3> gravity{0.0, 0.0, -9.81};
  double airDensity = 1.29;  ///< [kg/m^3]
  uint64_t seed = 1;
  uint64_t stage = 0;
  double volume = 0.0;                                ///< snow volume emitted this stage [m^3]
  std::array<double, 3> sourceOrigin{0.0, 0.0, 0.0};  ///< spawn rectangle origin + a u + b v
  std::array<double, 3> sourceU{1.0, 0.0, 0.0};
  std::array<double, 3> sourceV{0.0, 1.0, 0.0};
  double packageRadius = 0.1;    ///< [m]
  double minSlideRadius = 0.03;  ///< [m]
  int slideSplit = 4;
  int updateEvery = 200;           ///< valid collisions per level-set update
  double slideAcceleration = 0.5;  ///< alpha of eq. 3.13
  bool turbulentDispersion = false;
  std::optional<std::array<double, 3>> domainMin, domainMax;  ///< default: scene + source box
  int threads = 0;                                            ///< 0: all cores
  double liftRadiusMax = 0.2;         ///< R of eq. 3.6 drawn in [0, this]; 0 disables lift
  double slideDepositFraction = 0.5;  ///< slide packages rest where h >= this share of flat h
  int maxGenerations = 24;            ///< rest-volume re-emissions before a rest is packed
  /// Angle-of-repose relaxation after each level-set update (an avalanche step,
  /// LocalLevelSetUpdater::relax): depth of the repose cone every snow point must carry, in
  /// package radii; the snow cut off goes back out as slide packages. 0 disables it.
  double avalancheDepth = 1.0;
  int maxFlightSteps = 200000;
  int maxSlideSteps = 20000;
  /// Extra packages (erosion re-entrainment, erosion.h): emitted after the source packages
  /// at these positions with these volumes [m^3] (each at most a package's volume).
  std::vector<std::array<double, 3>> entrainPositions;
  std::vector<double> entrainVolumes;
  /// Scour (scour.h): CFD wall faces (centre, size sqrt(area) [m], friction velocity u*
  /// [m/s]). Of the packages landing near a face, the share scourLaw gives for its u* and
  /// scourThreshold settles; the rest saltates on. Empty (the default): every landing settles.
  std::vector<std::array<double, 3>> scourPoints;
  std::vector<double> scourSizes, scourUStar;
  double scourThreshold = 0.0;         ///< u*t [m/s]
  std::string scourLaw = "threshold";  ///< or "tominaga": the share that sticks (scour.h)

  /// How settled snow joins the level set: "package" (package_deposition.h, the thesis §3.5:
  /// every valid collision writes its f_c shape, every updateEvery collisions) or "flux"
  /// (flux_deposition.h: what settles in a sub-step is gathered and grown as one layer).
  std::string deposition = "package";
  int subSteps = 4;  ///< flux: growths a stage at least (a few more settle what the repose sheds)
  int batches = 4;   ///< flux: independent package batches (RNG streams, spawn shifts), >= 2
  double kernelRadius = 2.0;  ///< flux: support radius of the spreading kernel [voxels], (0, 3]
  uint64_t packageCount = 0;  ///< flux: packages a stage; 0: volume / package volume
  /// flux: relative standard error of the deposit at errorCell to reach, by tracing more
  /// packages after the first sub-step (up to maxPackages); 0: packageCount as given.
  double targetError = 0.0;
  uint64_t maxPackages = 4000000;
  double errorCell = 1.0;  ///< [m] horizontal cell of the error estimate
  bool flux() const { return deposition == "flux"; }

  /// @throw std::invalid_argument naming the parameter and the accepted range.
  void validate(double voxelSize) const;
};

/// Volumes [m^3] and counters of one stage. emitted + eroded = deposited + left + discarded +
/// inFlight + sliding holds exactly (up to rounding).
struct StageStats {
  double emitted = 0, deposited = 0, left = 0, discarded = 0, inFlight = 0, sliding = 0;
  double eroded = 0;    ///< volume of the entrained packages (StageParams::entrainVolumes)
  double levelSet = 0;  ///< measured change of the snow-only volume (Scene::snowVolume)
  uint64_t packages = 0, slidePackages = 0, collisions = 0, updates = 0;
  uint64_t unstable = 0, cancelled = 0, released = 0, discardedPackages = 0;
  /// Discards at the flight or slide step limits (maxFlightSteps, maxSlideSteps).
  uint64_t discardedSteps = 0;
  /// Part of deposited: rests still unplaced after maxGenerations re-emissions, packages held
  /// in place 400 steps or shut in closed snow, settled where they stopped as the f_c
  /// shape flat ground holds (squeezed into gaps the grid cannot resolve).
  double packed = 0;
  uint64_t packedPackages = 0;
  /// Landings in a scour zone (StageParams::scourPoints) that saltated on instead of settling.
  uint64_t hops = 0;
  uint64_t scourLandings = 0;  ///< landings tested against the scour zones (hops among them)
  /// Saltating packages held in place 400 steps (against a wall, where surface winds meet):
  /// their saltation stops and they settle like any package (flux convergence).
  uint64_t saltationStops = 0;
  /// Snow the angle-of-repose relaxation took off the level set and re-emitted as slide
  /// packages (deposited is net of it), and the number of removals.
  double avalanched = 0;
  uint64_t avalanches = 0;
  double maxSlopeDeg = 0, thetaAORDeg = 0;
  /// Flux deposition: level-set growths, their re-distanced passes, and the median over
  /// snow-covered errorCell cells of the deposit's relative standard error (batches' spread).
  uint64_t subSteps = 0, growthPasses = 0, errorCells = 0;
  double relativeError = 0;
  /// Flux deposition with a target error: packages the target needed when maxPackages capped
  /// the stage (0: not capped).
  uint64_t packagesNeeded = 0;
  /// Flux deposition: volume with no interface of its object in reach of the kernel, packed
  /// as an f_c shape instead (part of deposited and packed).
  double stray = 0;
  /// Flux deposition: volume over a share's growth's thickness cap where settles crowd,
  /// summed over the growths it waited for (deferred, grown later); and what crowded past the
  /// cap in the rounds after the shares, piled as f_c shapes where it settled (part of
  /// deposited and packed).
  double deferred = 0, piled = 0;
  uint64_t voxels = 0;
  double seconds = 0, updateSeconds = 0;
};

}  // namespace snow
