// Raised-cosine bell-shaped sigmoids (algorithm.md section 2.1).
#pragma once

namespace uvms::icat {

// IncBell(x; xa, xb; y0, y1): y0 for x <= xa, y1 for x >= xb, raised cosine in between (C1, monotone).
// A degenerate band (xb <= xa) is a step at xa: y0 for x < xa, y1 otherwise. Configuration code must
// reject such bands where continuity matters; the function itself never throws.
double incBell(double x, double xa, double xb, double y0 = 0.0, double y1 = 1.0) noexcept;

// DecBell(x; xa, xb; y0, y1): y1 for x <= xa, y0 for x >= xb; incBell + decBell == y0 + y1.
// Degenerate band: y1 for x < xa, y0 otherwise.
double decBell(double x, double xa, double xb, double y0 = 0.0, double y1 = 1.0) noexcept;

}  // namespace uvms::icat
