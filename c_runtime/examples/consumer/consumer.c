/* A program outside this tree that uses an installed quadnmpc (CMake: find_package(quadnmpc), or
 * pkg-config) and takes one step of the paper's point stabilisation. Prints
 *   quadnmpc <qn_version()> <status of the step>
 * and exits 0 when the step solved and the library, its header and (when the build passes
 * QN_PACKAGE_VERSION) the package that found it agree on the version. */
#include <stdio.h>
#include <string.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"

int main(void)
{
    const double x0[QN_NX] = {1.0, 0.0, 1.0, 0, 0, 0, 0, 0}, x_ref[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};
    double u[QN_NU];
    qn_options o;
    qn_solver *s = NULL;
    int rc = qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_cpu_time = 10.0; /* a test, not a control loop: do not time out on a loaded machine */
    if (rc == QN_OK)
        rc = qn_create_status(&qn_problem_paper_proposed, &o, &s);
    if (rc == QN_OK)
        rc = qn_solve(s, x0, x_ref, u, NULL);
    qn_free(s);
    printf("quadnmpc %s %s\n", qn_version(), qn_status_string(rc));
    if (strcmp(qn_version(), QN_VERSION) != 0) {
        fprintf(stderr, "library %s, header %s\n", qn_version(), QN_VERSION);
        return 1;
    }
#ifdef QN_PACKAGE_VERSION
    if (strcmp(qn_version(), QN_PACKAGE_VERSION) != 0) {
        fprintf(stderr, "library %s, package %s\n", qn_version(), QN_PACKAGE_VERSION);
        return 1;
    }
#endif
    return rc == QN_OK ? 0 : 1;
}
