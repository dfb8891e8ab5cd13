// pickpose/geometry/rounding.h: internal helper of the geometry sources (not API).
#pragma once

#include <cmath>

namespace pickpose {

// static_cast<int>(std::lround(x)) (halves away from zero) for float or double, inline: libm's
// lround is a function call, and projections round every point. Exact: x - trunc(x) is exact in
// binary floating point; magnitudes beyond 2^30 (and NaN) go to lround itself.
template <class Real>
inline int RoundToInt(Real x) {
  if (!(std::abs(x) < Real(1073741824))) return static_cast<int>(std::lround(x));
  const int i = static_cast<int>(x);
  const Real fraction = x - static_cast<Real>(i);
  return i + (fraction >= Real(0.5)) - (fraction <= Real(-0.5));
}

}  // namespace pickpose
