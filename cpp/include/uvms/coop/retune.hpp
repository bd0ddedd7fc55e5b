// The Constrained law's re-tune (algorithm.md 8.3 R-b, JOE17): a second iCAT solve over ydot with the
// cooperation constraint J_t ydot = xdot_c at top priority (6 rows, A = I, a_T = 1), then every level
// of the agent's own hierarchy with this cycle's J, a, xref and a_T, then the same damping level. The
// proposal that pairs with it is J_t ydot of the agent's one-run solve (the consistency rule of 8.3).
#pragma once
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/icat/hierarchy.hpp"

namespace uvms::coop {

// The re-tune hierarchy for an agent hierarchy `own` whose object level is `objectLevel` (its
// regularisation is the cooperation level's). Configuration time (allocates, throws on bad input).
icat::HierarchySpec constrainedRetuneSpec(const icat::HierarchyModel& own, int objectLevel);

// Copies own's level inputs of this cycle below the constraint and solves; the result is retune.ydot
// (zero on error). retune must have been built from constrainedRetuneSpec(ownModel, ...). Jt: 6 x dof.
// Allocation-free, noexcept.
Status constrainedRetune(const icat::HierarchyModel& retuneModel, icat::HierarchyData& retune,
                         const icat::HierarchyData& own, ConstMatrixRef Jt, const Vector6& xc) noexcept;

}  // namespace uvms::coop
