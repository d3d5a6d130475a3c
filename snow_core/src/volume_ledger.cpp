// The volume bookkeeping of one stage. See volume_ledger.h.
#include "snow_core/volume_ledger.h"

namespace snow {

void VolumeLedger::pack(double volume, double gain, double renorm) {
  deposited_ += gain + renorm;
  packed_ += gain + renorm;
  const double rest = volume - gain - renorm - debt_;
  debt_ = rest < 0.0 ? -rest : 0.0;
  if (rest > 0.0) crumbs_.volume += rest;  // re-emitted with the crumbs; never dropped
}

double VolumeLedger::restScale(const std::vector<double>& rests, double renorm) {
  double pos = 0.0, neg = 0.0;
  for (double r : rests) (r > 0.0 ? pos : neg) += r;
  const double avail = pos + neg - renorm - debt_;
  if (!(avail >= 0.0)) {
    debt_ = -avail;
    return 0.0;
  }
  debt_ = 0.0;
  return pos > 0.0 ? avail / pos : 0.0;
}

void VolumeLedger::close(StageStats& st) const {
  st.emitted = emitted_;
  st.eroded = eroded_;
  st.deposited = deposited_;
  st.left = left_;
  st.discarded = discarded_ - debt_;
  st.packed = packed_;
  st.avalanched = avalanched_;
  st.inFlight = st.sliding = 0.0;
}

}  // namespace snow
