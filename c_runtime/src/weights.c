/* The weights a solver may run with (qn_set_weights, qn_check_weights): every q_i, r_i finite and
 * > 0, the weight condition (16) r_i <= gain_i q_(5+i) for the proposed controller (so Theorem 2's
 * premise keeps holding), and a Riccati solution at hover (the cold-start gain, the terminal T).
 * The refusal names the weight, its value and its limit in one line, worded as the Python side
 * words it (codegen/certificate.py weight_refusal). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

/* "q3 = 0 must be finite and > 0" */
static int not_positive(char *message, char name, int i, double value)
{
    if (message)
        snprintf(message, QN_MESSAGE_SIZE, "%c%d = %g must be finite and > 0", name, i + 1, value);
    return 1;
}

int qn_weights_refused(const qn_problem *pr, const double q[QN_NX], const double r[QN_NU],
                       double P[QN_NX * QN_NX], double K[QN_NU * QN_NX], char *message)
{
    int i;
    for (i = 0; i < QN_NX; ++i)
        if (!(isfinite(q[i]) && q[i] > 0))
            return not_positive(message, 'q', i, q[i]);
    for (i = 0; i < QN_NU; ++i)
        if (!(isfinite(r[i]) && r[i] > 0))
            return not_positive(message, 'r', i, r[i]);
    if (pr->controller == QN_CONTROLLER_PROPOSED)
        for (i = 0; i < QN_NU; ++i) {
            double gain = pr->weight_limit_gain[i], limit = gain * q[5 + i];
            if (r[i] > limit) {
                if (message)
                    snprintf(message, QN_MESSAGE_SIZE,
                             "r%d = %g exceeds its limit %g of the weight condition (16) (%g q%d)", i + 1, r[i],
                             limit, gain, i + 6);
                return 1;
            }
        }
    if (!qn_riccati(pr->hover_a, pr->hover_b, q, r, P, K)) {
        if (message)
            snprintf(message, QN_MESSAGE_SIZE, "the Riccati equation at hover has no solution for these weights");
        return 1;
    }
    return 0;
}

qn_status qn_check_weights(const qn_problem *problem, const double q[QN_NX], const double r[QN_NU], char *message)
{
    double P[QN_NX * QN_NX], K[QN_NU * QN_NX];
    if (message)
        message[0] = '\0';
    if (!problem || !q || !r)
        return QN_ERR_NULL;
    return qn_weights_refused(problem, q, r, P, K, message) ? QN_ERR_WEIGHTS : QN_OK;
}

/* ---- the weights of a solver ------------------------------------------------------------- */

static double *theta(const qn_solver *s) { return s->p + qn_layout_theta(&s->sz); }

qn_status qn_set_weights(qn_solver *s, const double q[QN_NX], const double r[QN_NU])
{
    double P[QN_NX * QN_NX], K[QN_NU * QN_NX], *th;
    if (!s || !q || !r)
        return QN_ERR_NULL;
    if (qn_weights_refused(s->problem, q, r, P, K, NULL))
        return QN_ERR_WEIGHTS;
    th = theta(s);
    memcpy(th + QN_THETA_Q, q, QN_NX * sizeof *th);
    memcpy(th + QN_THETA_R, r, QN_NU * sizeof *th);
    if (s->problem->controller == QN_CONTROLLER_TERMINAL)
        memcpy(th + QN_THETA_T, P, sizeof P);
    memcpy(s->cold_start_gain, K, sizeof K);
    s->have_previous = 0; /* V_N of the old weights is another OCP's */
    return QN_OK;
}

qn_status qn_get_weights(const qn_solver *s, double q[QN_NX], double r[QN_NU])
{
    if (!s || !q || !r)
        return QN_ERR_NULL;
    memcpy(q, theta(s) + QN_THETA_Q, QN_NX * sizeof *q);
    memcpy(r, theta(s) + QN_THETA_R, QN_NU * sizeof *r);
    return QN_OK;
}

qn_status qn_get_terminal_weight(const qn_solver *s, double T[QN_NX * QN_NX])
{
    if (!s || !T)
        return QN_ERR_NULL;
    memcpy(T, theta(s) + QN_THETA_T, QN_NX * QN_NX * sizeof *T);
    return QN_OK;
}
