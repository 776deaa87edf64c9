/* quadnmpc: the contract between the runtime and generated code (codegen/emit.py writes the
 * descriptors, CasADi the functions). Firmware needs only quadnmpc.h; this header is for the
 * generated files, the runtime, and tools that read a descriptor's data. */
#ifndef QUADNMPC_PROBLEM_H
#define QUADNMPC_PROBLEM_H

#include "quadnmpc.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef int qn_casadi_int; /* casadi_int of the generated code (emit.py CASADI_INT) */

/* One CasADi-generated function: its entry points (see CasADi's generated C). */
typedef struct qn_function {
    const char *name;
    int (*eval)(const double **arg, double **res, qn_casadi_int *iw, double *w, int mem);
    int (*work)(qn_casadi_int *sz_arg, qn_casadi_int *sz_res, qn_casadi_int *sz_iw, qn_casadi_int *sz_w);
    qn_casadi_int (*n_in)(void);
    qn_casadi_int (*n_out)(void);
    const qn_casadi_int *(*sparsity_in)(qn_casadi_int i);
    const qn_casadi_int *(*sparsity_out)(qn_casadi_int i);
} qn_function;

typedef enum qn_ipopt_option_kind { QN_IPOPT_STR = 0, QN_IPOPT_INT = 1, QN_IPOPT_NUM = 2 } qn_ipopt_option_kind;

/* One Ipopt option the runtime sets on every solver of the variant. */
typedef struct qn_ipopt_option {
    const char *name;
    qn_ipopt_option_kind kind;
    const char *str_value;
    int int_value;
    double num_value;
} qn_ipopt_option;

typedef enum qn_controller {
    QN_CONTROLLER_PROPOSED = 0,  /* running cost (14), no terminal ingredients */
    QN_CONTROLLER_TERMINAL = 1   /* baseline: constant u_r and a Riccati terminal weight */
} qn_controller;

/* One method's stability certificate of the variant (codegen/certificate.py verdicts). */
typedef struct qn_certificate {
    const char *method;            /* "paper" (the growth bound (25)) or "numeric" (Riccati, near hover) */
    int available;                 /* 0 when the method does not apply to the config */
    double alpha_N;                /* performance index (8) at this horizon */
    int stabilizing_horizon;       /* smallest N with alpha_N > 0; 0 when none was found */
    int certified_stable;          /* 1 when Theorem 1 applies by this method and the method holds
                                      (0 for "paper" always: its bound is refuted, docs/results.md) */
} qn_certificate;

/* theta, the run-time parameters at the end of p (codegen/ocp.py THETA_BLOCKS): the weights, the
 * terminal weight, the constants of the model (11) and the estimated disturbance d. The generated
 * functions take them as numbers, so one function set serves every setting of a (controller, N). */
#define QN_THETA_Q 0                          /* diag Q (QN_NX) */
#define QN_THETA_R (QN_THETA_Q + QN_NX)       /* diag R (QN_NU) */
#define QN_THETA_T (QN_THETA_R + QN_NU)       /* T, row-major (QN_NX * QN_NX); zero for the proposed */
#define QN_THETA_MODEL (QN_THETA_T + QN_NX * QN_NX) /* delta, tau_phi, K_phi, tau_theta, K_theta, g, yaw */
#define QN_THETA_D (QN_THETA_MODEL + 7)      /* d, world-frame acceleration of the model, m/s^2 (3) */
#define QN_THETA_B (QN_THETA_D + 3)          /* b, attitude bias of the model's attitude loop, rad (2) */
#define QN_N_THETA (QN_THETA_B + 2)

/* The disturbance observer (codegen/observer.py): its state s = [p^ (3), v^ (3), d^ (3), b^ (2),
 * attitude^ (2), P (9), P_phi (4), P_theta (4)], whose estimate [d^, b^] (QN_OBSERVER_ESTIMATE, at
 * QN_OBSERVER_D) is theta's d and b; its noise numbers (acceleration_std, disturbance_rate,
 * position_std, velocity_std, initial_disturbance_std, attitude_std, attitude_model_std,
 * attitude_bias_rate, initial_attitude_bias_std) and the bound's [thrust, roll cmd, pitch cmd, roll,
 * pitch] limits. */
#define QN_OBSERVER_STATE 30
#define QN_OBSERVER_D 6
#define QN_OBSERVER_B 9
#define QN_OBSERVER_ESTIMATE 5
#define QN_OBSERVER_NOISE 9
#define QN_OBSERVER_BOUNDS 5

/* Where the blocks of w, g and p lie (codegen/ocp.py Layout, written by codegen into every
 * descriptor): layout.c, the cold start and the KKT ordering read these numbers, none keeps its
 * own. In doubles: X_k at w[x_offset + k stage], U_k at w[u_offset + k stage] (k < N), X_N last;
 * block k of g at g[k g_block]; x0 at p[p_x0], x_ref_k at p[p_ref + k nx], theta at p[p_theta]. */
typedef struct qn_layout {
    int stage;       /* w entries per stage k < N: X_k and U_k */
    int x_offset;    /* X_0 in w */
    int u_offset;    /* U_0 in w */
    int g_block;     /* g entries per block: X_0 - x0, then X_{k+1} - f(X_k, U_k) */
    int p_x0;        /* x0 in p */
    int p_ref;       /* x_ref_0 in p */
    int p_theta;     /* theta in p */
} qn_layout;

/* A generated variant: the NLP (2)-(3) by multiple shooting with
 *   w = [X_0, U_0, X_1, U_1, ..., U_{N-1}, X_N]            (n_w = N (nx + nu) + nx)
 *   g = [X_0 - x0, X_{k+1} - f_delta(X_k, U_k)], all = 0    (n_g = (N + 1) nx)
 *   p = [x0, x_ref_0, ..., x_ref_N, theta]                   (n_p = (N + 2) nx + n_theta)
 * Ipopt evaluates nlp_f(w,p), nlp_grad_f(w,p), nlp_g(w,p), nlp_jac_g(w,p) and the lower
 * triangle nlp_hess_l(w,p,obj_factor,lam_g). dyn_disc(x,u,theta) is the Euler model (11);
 * stage_cost(x,u,x_ref,theta) the running cost l of the controller. The observer's
 * observer_step(s,x,x_prev,u_prev,theta,noise,anchor) is one Kalman step (anchor 1: a restart from x)
 * and disturbance_bound(e,lo,hi,theta) the estimate e = [d, b] whose equilibrium lies inside lo..hi. */
struct qn_problem {
    int abi_version;               /* QN_ABI_VERSION the descriptor was written for */
    const char *name;              /* variant, e.g. "paper_proposed" */
    qn_controller controller;
    const char *controller_name;   /* "proposed" or "terminal" */
    const char *config_digest;     /* SHA-256 (hex) of the config numbers that shape the OCP */
    int horizon;                   /* N */
    double delta;                  /* sampling time of (11), s */
    int nx, nu;                    /* QN_NX, QN_NU */
    int n_w, n_g, n_p, n_theta;
    const double *lbw, *ubw;       /* n_w each; +-INFINITY where unbounded */
    const double *lbg, *ubg;       /* n_g each */
    const double *u_init;          /* nu: the hover input of the first fallback (no plan yet) */
    const double *cold_start_gain; /* nu x nx, row-major: K of the cold start's rollout
                                      u = u_init - K (x - x_ref), the LQR gain of (11) at hover
                                      for the generated weights */
    const double *theta;           /* n_theta: the generated weights, T and model constants */
    const double *hover_a;         /* nx x nx, row-major: (11) linearised at hover, d f / d x */
    const double *hover_b;         /* nx x nu, row-major: d f / d u */
    const double *weight_limit_gain; /* 3: (16) reads r_i <= gain_i q_(5+i) (0-based q) */
    qn_options default_options;    /* from the config's [solver] table */
    const qn_ipopt_option *ipopt_options;       /* set once, at qn_create */
    int n_ipopt_options;
    const qn_ipopt_option *cold_ipopt_options;  /* set before every cold solve (no plan to start from) */
    int n_cold_ipopt_options;
    const qn_ipopt_option *warm_ipopt_options;  /* set before every warm solve (the plan, shifted) */
    int n_warm_ipopt_options;
    /* the certificate of the config's method ([certificate] method; codegen enforced it) */
    double alpha_N;                /* performance index (8) at this horizon */
    int stabilizing_horizon;       /* smallest N with alpha_N > 0; 0 when none was found */
    int certified_stable;          /* 1 only when a certificate that holds (numeric) gives alpha_N > 0 */
    const char *certificate_method;
    qn_certificate certificates[2]; /* both methods' verdicts: paper, numeric */
    qn_function nlp_f, nlp_grad_f, nlp_g, nlp_jac_g, nlp_hess_l, dyn_disc, stage_cost;
    qn_layout layout;              /* where each stage lives in w, g and p */
    const double *observer_noise;  /* QN_OBSERVER_NOISE: the config's [observer] table */
    qn_function observer_step, disturbance_bound;
};

#ifdef __cplusplus
}
#endif

#endif /* QUADNMPC_PROBLEM_H */
