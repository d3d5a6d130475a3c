#pragma once
/// @file package.h
/// @brief A package of one stage (a snow package in flight or a slide package on the surface,
/// Hinks 2006 §3.4-§3.5) and the event one advance of it ends with.
/// @details A package's state is its PackageMode (what moves it now) and its
/// SaltationHistory (what its saltation came to since it was emitted). The two are
/// independent: a package that saltated can be released into flight and land again, and it
/// keeps the history, which sets its trap rule (PackageMover) and what its rests inherit.

#include <cmath>
#include <cstdint>
#include <vector>

#include "snow_core/deposit.h"
#include "snow_core/motion.h"
#include "snow_core/rng.h"

namespace snow {

/// What moves a package now.
enum class PackageMode {
  kFlying,     ///< carried by the wind, falling (motion.h, eq. 3.3-3.10)
  kSliding,    ///< on the surface, accelerated by gravity along it (eq. 3.11-3.16)
  kSaltating,  ///< on the surface, driven by the wind at the saltation speed (saltation.h)
  /// On the surface after its saltation ended here (this spot's landing was tested): it slides
  /// by gravity to a rest without a new landing test, or climbs on if downhill is upwind.
  kSettling,
};

/// What a package's saltation came to since it was emitted.
enum class SaltationHistory {
  kNone,      ///< never saltated
  kSaltated,  ///< has saltated: held in place, its saltation stops (it does not pack)
  /// Its saltation got nowhere and was stopped: it never saltates again and settles like any
  /// package; the rests of its deposit inherit this.
  kStopped,
};

/// A snow package (flying) or slide package (on the surface).
struct Package {
  Flyer f;
  Rng rng;
  double volume = 0, radius = 0;
  uint32_t id = 0;
  int generation = 0;  ///< rest re-emissions that led to this package
  int batch = -1;      ///< flux deposition: its batch of the error estimate (-1: common to all)
  PackageMode mode = PackageMode::kFlying;
  SaltationHistory saltation = SaltationHistory::kNone;
  int steps = 0;
  Vec3d anchor{0.0};  ///< position at the last trap check

  bool flying() const { return mode == PackageMode::kFlying; }
  bool stopped() const { return saltation == SaltationHistory::kStopped; }
};

/// Volume of a spherical package of radius @a r [m^3].
inline double packageVolume(double r) {
  return 4.0 / 3.0 * 3.14159265358979323846 * std::pow(r, 3);
}

enum class EventKind { kLeft, kDiscard, kDeposit, kSplit, kPack };

/// What a package's advance ended with; the stage resolves the events in batch order.
struct Event {
  EventKind kind = EventKind::kDiscard;
  CollisionVerdict verdict = CollisionVerdict::kUnstable;
  Deposit deposit;  ///< kDeposit
  Vec3d impact{0.0}, normal{0.0, 0.0, 1.0};
  /// kDeposit with the flux deposition: the deposit object's own normal, read where no other
  /// object hides its snow (UnionField::visibleGrad); the layer is spread about it.
  Vec3d objectNormal{0.0, 0.0, 1.0};
  bool released = false;    ///< dropped off the surface into flight on the way
  uint32_t hops = 0;        ///< landings in a scour zone that saltated on
  uint32_t landings = 0;    ///< landings tested against the scour zones
  uint32_t stops = 0;       ///< saltation stopped where it got nowhere
  std::vector<Vec3d> path;  ///< slide positions (trace only)
};

}  // namespace snow
