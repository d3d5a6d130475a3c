// The Monte-Carlo error of a flux-deposition stage. See settles.h.
#include "snow_core/settles.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

namespace snow {

double relativeError(const Settles& s, double cell, double covered, uint64_t& cells) {
  const size_t nb = size_t(std::max(s.batches, 2));
  cells = 0;
  // Per column: each batch's deposit, and (last) what is common to all.
  std::map<std::pair<int64_t, int64_t>, std::vector<double>> sums;
  for (size_t i = 0; i < s.at.size(); ++i) {
    const auto key = std::make_pair(int64_t(std::floor(s.at[i].x() / cell)),
                                    int64_t(std::floor(s.at[i].y() / cell)));
    std::vector<double>& v = sums[key];
    if (v.empty()) v.assign(nb + 1, 0.0);
    v[s.batch[i] >= 0 ? size_t(s.batch[i]) : nb] += s.volume[i];
  }
  std::vector<double> rel;
  for (const auto& kv : sums) {
    const std::vector<double>& v = kv.second;
    double mean = 0.0;
    for (size_t k = 0; k < nb; ++k) mean += v[k];
    const double total = mean + v[nb];
    mean /= double(nb);
    if (!(total > covered)) continue;
    double var = 0.0;
    for (size_t k = 0; k < nb; ++k) var += (v[k] - mean) * (v[k] - mean);
    var /= double(nb - 1);
    rel.push_back(std::sqrt(double(nb) * var) / total);
  }
  if (rel.empty()) return 0.0;
  cells = rel.size();
  std::nth_element(rel.begin(), rel.begin() + long(rel.size() / 2), rel.end());
  return rel[rel.size() / 2];
}

}  // namespace snow
