/* Status names (the same words as codegen/solution.py) and Ipopt's return statuses. */
#include <IpStdCInterface.h>
#include <IpoptConfig.h>

#include "internal.h"

const char *qn_version(void) { return QN_VERSION; }

const char *qn_ipopt_version(void) { return IPOPT_VERSION; }

int qn_abi_version(void) { return QN_ABI_VERSION; }

int qn_version_number(void) { return QN_VERSION_MAJOR * 10000 + QN_VERSION_MINOR * 100 + QN_VERSION_PATCH; }

const char *qn_status_string(qn_status status)
{
    switch (status) {
    case QN_OK: return "ok";
    case QN_ACCEPTABLE: return "acceptable";
    case QN_FALLBACK_MAX_ITER: return "fallback_max_iter";
    case QN_FALLBACK_CPU_TIME: return "fallback_cpu_time";
    case QN_FALLBACK_SOLVER_FAILED: return "fallback_solver_failed";
    case QN_FALLBACK_DEADLINE: return "fallback_deadline";
    case QN_ERR_BAD_INPUT: return "bad_input";
    case QN_ERR_NULL: return "null_argument";
    case QN_ERR_OPTIONS: return "bad_options";
    case QN_ERR_IPOPT: return "ipopt_error";
    case QN_ERR_ALLOC: return "out_of_memory";
    case QN_ERR_PROBLEM: return "bad_problem";
    case QN_ERR_WEIGHTS: return "bad_weights";
    case QN_ERR_SIZE: return "bad_size";
    case QN_ERR_BOUNDS: return "bad_bounds";
    default: return "unknown";
    }
}

int qn_status_has_input(qn_status status)
{
    switch (status) {
    case QN_OK:
    case QN_ACCEPTABLE:
    case QN_FALLBACK_MAX_ITER:
    case QN_FALLBACK_CPU_TIME:
    case QN_FALLBACK_SOLVER_FAILED:
    case QN_FALLBACK_DEADLINE:
    case QN_ERR_BAD_INPUT: return 1;
    default: return 0;
    }
}

/* The names of Ipopt's ApplicationReturnStatus, as the casadi backend reports them. */
const char *qn_ipopt_status_string(int ipopt_status)
{
    switch (ipopt_status) {
    case Solve_Succeeded: return "Solve_Succeeded";
    case Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Diverging_Iterates: return "Diverging_Iterates";
    case User_Requested_Stop: return "User_Requested_Stop";
    case Feasible_Point_Found: return "Feasible_Point_Found";
    case Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Restoration_Failed: return "Restoration_Failed";
    case Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Invalid_Option: return "Invalid_Option";
    case Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Unrecoverable_Exception: return "Unrecoverable_Exception";
    case NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Insufficient_Memory: return "Insufficient_Memory";
    case Internal_Error: return "Internal_Error";
    case QN_IPOPT_NOT_CALLED: return "not_called";
    default: return "unknown";
    }
}

/* Solved, or which fallback (the same mapping as codegen/reference.py IPOPT_STATUS). */
qn_status qn_status_from_ipopt(int ipopt_status)
{
    switch (ipopt_status) {
    case Solve_Succeeded: return QN_OK;
    case Solved_To_Acceptable_Level: return QN_ACCEPTABLE;
    case Maximum_Iterations_Exceeded: return QN_FALLBACK_MAX_ITER;
    case Maximum_CpuTime_Exceeded: return QN_FALLBACK_CPU_TIME;
    default: return QN_FALLBACK_SOLVER_FAILED;
    }
}
