#include "emd.h"

#include <stdexcept>

namespace genudc {

EmdMethod parse_emd_method(const std::string& name) {
  if (name == "exact") return EmdMethod::exact;
  if (name == "approx" || name == "auction") return EmdMethod::auction;
  throw std::invalid_argument("unknown EMD method '" + name + "' (approx, exact)");
}

const char* emd_method_name(EmdMethod m) { return m == EmdMethod::exact ? "exact-hungarian" : "auction"; }

void check_emd_pair(const PointCloud& a, const PointCloud& b) {
  if (a.empty() || a.size() != b.size())
    throw std::invalid_argument("emd: the two clouds need the same, non-zero number of points (" + std::to_string(a.size()) +
                                " vs " + std::to_string(b.size()) + ")");
  check_cloud(a, "emd");  // NaN/inf or float-limit costs would never settle (auction) or corrupt the matching
  check_cloud(b, "emd");
}

double emd(const PointCloud& a, const PointCloud& b, EmdMethod method) {
  return method == EmdMethod::exact ? emd_exact(a, b) : emd_auction(a, b);
}

std::vector<double> emd_matrix(const std::vector<PointCloud>& a, const std::vector<PointCloud>& b, bool same_set,
                               EmdMethod method, Progress* progress) {
  // A set against itself: i < j only, mirrored (the auction's value may differ by at most eps_final
  // between the two bidding directions; the mirrored matrix uses the i-bids-for-j one).
  return pairwise_matrix(int(a.size()), int(b.size()), same_set, [&](int i, int j) { return emd(a[i], b[j], method); },
                         progress);
}

}  // namespace genudc
