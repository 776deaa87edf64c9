/* Ipopt's two process-CPU clocks, replaced by cheap ones (docs/c_runtime.md, "Ipopt's clocks").
 *
 * Ipopt 3.11 times every task it runs (TimedTask::Start/End) with CpuTime() and SysTime(), each a
 * getrusage system call: ~260 a solve, ~10 % of a warm solve's time, and 3.11 has no option to turn
 * its timing off. Debian's libipopt calls both through its PLT, so these definitions, exported by
 * the library and by every program that links it, take their place. Nothing of quadnmpc reads
 * them: the runtime enforces max_cpu_time on its own clocks (qn_iteration) and Ipopt's own limit
 * is off (options.c). Left out of the build by QN_IPOPT_TIMING=1 (build.mk). */
#include <IpUtils.hpp>

#include "internal.h"

#pragma GCC visibility push(default)
namespace Ipopt {

/* the monotonic clock (vDSO, no system call): Ipopt's "CPU" times become wall times */
Number CpuTime() { return qn_monotonic_time(); }

/* no system time: Ipopt's "sys" times are 0 */
Number SysTime() { return 0.; }

} // namespace Ipopt
#pragma GCC visibility pop
