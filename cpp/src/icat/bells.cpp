#include "uvms/icat/bells.hpp"

#include <cmath>

namespace uvms::icat {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

double incBell(double x, double xa, double xb, double y0, double y1) noexcept {
  if (!(xb > xa)) return x < xa ? y0 : y1;
  if (x <= xa) return y0;
  if (x >= xb) return y1;
  return y0 + (y1 - y0) * 0.5 * (1.0 - std::cos(kPi * (x - xa) / (xb - xa)));
}

double decBell(double x, double xa, double xb, double y0, double y1) noexcept {
  if (!(xb > xa)) return x < xa ? y1 : y0;
  if (x <= xa) return y1;
  if (x >= xb) return y0;
  return y0 + (y1 - y0) * 0.5 * (1.0 + std::cos(kPi * (x - xa) / (xb - xa)));
}

}  // namespace uvms::icat
