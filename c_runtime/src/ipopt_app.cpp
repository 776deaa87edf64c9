/* One Ipopt application per solver, behind the C functions of internal.h.
 *
 * Ipopt 3.11's C interface builds a new IpoptApplication, reads every option and rebuilds the
 * algorithm on each IpoptSolve. Here the application, its options and the TNLP live as long as
 * the solver: the first solve is OptimizeTNLP, later ones ReOptimizeTNLP, which re-initializes
 * the algorithm from the current options (an options list that keeps its answers,
 * ipopt_options.cpp) and starting point but keeps what was built.
 *
 * Ipopt's warm_start_same_structure also keeps the NLP's spaces, the KKT structure and the NLP
 * scaling; it is set for a solve only when what it keeps is what that solve would build again
 * (same_structure below), so flights are the same bit for bit with or without it. No exception
 * leaves this file. */
#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#include <HSLLoader.h>

#include <cmath>
#include <cstring>
#include <new>

#include <IpIpoptCalculatedQuantities.hpp>
#include <IpIpoptNLP.hpp>
#include <IpNLPScaling.hpp>

#include "internal.h"
#include "ipopt_options.hpp"
#include "kkt_block.h"
#include "kkt_ldl.h"

namespace {

using Ipopt::Index;
using Ipopt::Number;

/* The OCP for Ipopt: sizes, bounds and starting point from the solver, functions from callbacks.c. */
class OcpTnlp : public Ipopt::TNLP {
public:
    explicit OcpTnlp(qn_solver *s) : s_(s) {}

    bool get_nlp_info(Index &n, Index &m, Index &nnz_jac_g, Index &nnz_h_lag, IndexStyleEnum &style)
    {
        n = s_->sz.n_w;
        m = s_->sz.n_g;
        nnz_jac_g = s_->sz.nnz_jac;
        nnz_h_lag = s_->sz.nnz_hess;
        style = C_STYLE;
        return true;
    }

    bool get_bounds_info(Index n, Number *x_l, Number *x_u, Index m, Number *g_l, Number *g_u)
    {
        const qn_problem *pr = s_->problem;
        copy(x_l, s_->lbw, n); /* the input bounds in effect (qn_set_input_bounds) */
        copy(x_u, s_->ubw, n);
        copy(g_l, pr->lbg, m);
        copy(g_u, pr->ubg, m);
        return true;
    }

    bool get_starting_point(Index n, bool init_x, Number *x, bool init_z, Number *z_L, Number *z_U, Index m,
                            bool init_lambda, Number *lambda)
    {
        if (init_x)
            copy(x, s_->w, n);
        if (init_z) {
            copy(z_L, s_->z_L, n);
            copy(z_U, s_->z_U, n);
        }
        if (init_lambda)
            copy(lambda, s_->lam_g, m);
        return true;
    }

    bool eval_f(Index, const Number *x, bool, Number &f) { return qn_eval_f(s_, x, &f) != 0; }
    bool eval_grad_f(Index, const Number *x, bool, Number *g) { return qn_eval_grad_f(s_, x, g) != 0; }
    bool eval_g(Index, const Number *x, bool, Index, Number *g) { return qn_eval_g(s_, x, g) != 0; }

    bool eval_jac_g(Index, const Number *x, bool, Index, Index nele, Index *row, Index *col, Number *values)
    {
        if (!values) { /* the structure, asked once */
            copy(row, s_->jac_row, nele);
            copy(col, s_->jac_col, nele);
            return true;
        }
        return qn_eval_jac_g(s_, x, values) != 0;
    }

    bool eval_h(Index, const Number *x, bool, Number obj_factor, Index, const Number *lambda, bool, Index nele,
                Index *row, Index *col, Number *values)
    {
        if (!values) {
            copy(row, s_->hess_row, nele);
            copy(col, s_->hess_col, nele);
            return true;
        }
        return qn_eval_hess_l(s_, x, obj_factor, lambda, values) != 0;
    }

    /* Ipopt's last iterate, solved or not (the caller decides from the status). */
    void finalize_solution(Ipopt::SolverReturn, Index n, const Number *x, const Number *z_L, const Number *z_U,
                           Index m, const Number *, const Number *lambda, Number obj_value,
                           const Ipopt::IpoptData *, Ipopt::IpoptCalculatedQuantities *cq)
    {
        /* what Ipopt's own summary prints: unscaled, max norm. They evaluate the NLP at the iterate,
         * which can throw (an evaluation error, a non-finite number): never out of this callback,
         * which would leak TNLPAdapter's arrays and turn the solve's status into an exception's. */
        try {
            if (cq) {
                s_->primal_infeasibility = cq->unscaled_curr_nlp_constraint_violation(Ipopt::NORM_MAX);
                s_->dual_infeasibility = cq->unscaled_curr_dual_infeasibility(Ipopt::NORM_MAX);
            }
        } catch (...) {
            s_->primal_infeasibility = s_->dual_infeasibility = NAN;
        }
        copy(s_->w, x, n);
        copy(s_->z_L, z_L, n);
        copy(s_->z_U, z_U, n);
        copy(s_->lam_g, lambda, m);
        s_->obj = obj_value;
    }

    /* (mode, iter, obj, inf_pr, inf_du, mu, d_norm, regularization_size, alpha_du, alpha_pr, ls_trials) */
    bool intermediate_callback(Ipopt::AlgorithmMode mode, Index iter, Number, Number, Number, Number, Number,
                               Number regularization_size, Number, Number, Index, const Ipopt::IpoptData *,
                               Ipopt::IpoptCalculatedQuantities *)
    {
        restored_ = restored_ || mode == Ipopt::RestorationPhaseMode;
        return qn_iteration(s_, iter, regularization_size) != 0;
    }

    /* Whether the solve under way has entered Ipopt's restoration phase, which rebuilds the shared
     * KKT structure for its own, larger system. */
    bool restored() const { return restored_; }
    void start() { restored_ = false; }

private:
    template <typename T> static void copy(T *dst, const T *src, Index n)
    {
        std::memcpy(dst, src, sizeof(T) * static_cast<size_t>(n));
    }

    qn_solver *s_;
    bool restored_ = false;
};

/* Statuses after which Ipopt may not have built its algorithm: the next solve builds it again. */
bool built(Ipopt::ApplicationReturnStatus st) { return st > Ipopt::Not_Enough_Degrees_Of_Freedom; }

} // namespace

struct qn_ipopt {
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
    Ipopt::SmartPtr<Ipopt::TNLP> tnlp;
    OcpTnlp *ocp;    /* tnlp's object */
    qn_solver *s;
    bool ready;      /* an algorithm exists: ReOptimizeTNLP */
    bool block;      /* MA27 is the block LDL^T (kkt_block.c), else SuiteSparse's LDL (kkt_ldl.c) */
    bool regular;    /* the last solve succeeded and never entered the restoration phase */
    unsigned bounds; /* s->bounds_version when Ipopt last built its spaces */
    Number *grad_f, *jac_g; /* n_w, nnz_jac: same_structure's evaluations at the starting point */
    qn_ipopt() : grad_f(NULL), jac_g(NULL) {}
    ~qn_ipopt()
    {
        delete[] grad_f;
        delete[] jac_g;
    }
};

namespace {

/* The KKT solver behind linear_solver ma27. Ipopt's registration is process-wide, so it is set
 * before every solve, inside the runtime's lock: solvers of either kind can share a process. */
void register_ma27(const qn_ipopt *ip)
{
    if (ip->block)
        LSL_setMA27(qn_kkt_block_ma27ad, qn_kkt_block_ma27bd, qn_kkt_block_ma27cd, qn_ma27id);
    else
        LSL_setMA27(qn_ma27ad, qn_ma27bd, qn_ma27cd, qn_ma27id);
}

/* An Ipopt option's value: the one set, else Ipopt's default (the Get*Value calls return false). */
Number option_number(const qn_ipopt *ip, const char *name)
{
    Number v = NAN;
    ip->app->Options()->GetNumericValue(name, v, "");
    return v;
}

/* Whether every |v[i]| <= most (not for NaN). */
bool within(const Number *v, int n, Number most)
{
    for (int i = 0; i < n; ++i)
        if (!(std::fabs(v[i]) <= most))
            return false;
    return true;
}

/* Whether gradient-based scaling (Ipopt's default, IpGradientScaling.cpp) would leave this solve
 * unscaled: no target gradients, and no objective gradient or constraint Jacobian entry at the
 * starting point above nlp_scaling_max_gradient. The evaluations are the ones Ipopt's would be. */
bool unscaled_at_start(qn_ipopt *ip)
{
    std::string method;
    Number most = option_number(ip, "nlp_scaling_max_gradient");
    ip->app->Options()->GetStringValue("nlp_scaling_method", method, "");
    if (method != "gradient-based" || option_number(ip, "nlp_scaling_obj_target_gradient") != 0.0
        || option_number(ip, "nlp_scaling_constr_target_gradient") > 0.0
        || !(option_number(ip, "nlp_scaling_min_value") <= 1.0) || option_number(ip, "obj_scaling_factor") != 1.0
        || !qn_eval_grad_f(ip->s, ip->s->w, ip->grad_f) || !qn_eval_jac_g(ip->s, ip->s->w, ip->jac_g))
        return false;
    return within(ip->grad_f, ip->s->sz.n_w, most) && within(ip->jac_g, ip->s->sz.nnz_jac, most);
}

/* Whether Ipopt's kept NLP scaling is none at all (objective factor 1, no x, c or d scaling). */
bool kept_unscaled(const qn_ipopt *ip)
{
    Ipopt::SmartPtr<Ipopt::IpoptNLP> nlp = ip->app->IpoptNLPObject();
    Ipopt::SmartPtr<Ipopt::NLPScalingObject> scaling = Ipopt::IsValid(nlp) ? nlp->NLP_scaling() : NULL;
    return Ipopt::IsValid(scaling) && scaling->apply_obj_scaling(1.0) == 1.0 && !scaling->have_x_scaling()
        && !scaling->have_c_scaling() && !scaling->have_d_scaling();
}

/* warm_start_same_structure for this solve: what Ipopt would keep is what it would build. The
 * spaces depend on which bounds are finite (unchanged since the last build: qn_set_input_bounds
 * counts) and on the equality rows (the descriptor's); the KKT structure on the spaces, unless
 * the last solve ended in or passed through restoration; the scaling on the starting point. */
bool same_structure(qn_ipopt *ip)
{
    return ip->regular && ip->bounds == ip->s->bounds_version && kept_unscaled(ip) && unscaled_at_start(ip);
}

} // namespace

extern "C" {

int qn_ipopt_create(qn_solver *s, qn_ipopt **out)
{
    qn_ipopt *ip = NULL;
    *out = NULL;
    try {
        ip = new qn_ipopt();
        /* the default application registers Ipopt's options and opens the console; its journalist
         * and registry serve an application whose options list keeps its answers */
        Ipopt::SmartPtr<Ipopt::IpoptApplication> base = new Ipopt::IpoptApplication();
        ip->app = new Ipopt::IpoptApplication(base->RegOptions(),
                                              qn_kept_options_list(base->RegOptions(), base->Jnlst()), base->Jnlst());
        ip->ocp = new OcpTnlp(s);
        ip->tnlp = ip->ocp;
        ip->s = s;
        ip->ready = ip->regular = false;
        ip->bounds = 0;
        ip->block = s->options.linear_solver == QN_LINEAR_SOLVER_BLOCK;
        ip->grad_f = new Number[s->sz.n_w];
        ip->jac_g = new Number[s->sz.nnz_jac];
        /* silent until the first solve applies print_level: a refused option prints otherwise */
        Ipopt::SmartPtr<Ipopt::Journal> console = ip->app->Jnlst()->GetJournal("console");
        if (Ipopt::IsValid(console))
            console->SetAllPrintLevels(Ipopt::J_NONE);
        /* the restoration phase's own objects are built for its system at every entry */
        if (!ip->app->Options()->SetStringValue("resto.warm_start_same_structure", "no")) {
            delete ip;
            return QN_ERR_IPOPT;
        }
        register_ma27(ip); /* before the first solve, which checks that MA27 is there */
        *out = ip;
        return QN_OK;
    } catch (std::bad_alloc &) {
        delete ip;
        return QN_ERR_ALLOC;
    } catch (...) {
        delete ip;
        return QN_ERR_IPOPT;
    }
}

int qn_ipopt_str_option(qn_ipopt *ip, const char *name, const char *value)
{
    try {
        return ip->app->Options()->SetStringValue(name, value) ? 1 : 0;
    } catch (...) {
        return 0;
    }
}

int qn_ipopt_int_option(qn_ipopt *ip, const char *name, int value)
{
    try {
        return ip->app->Options()->SetIntegerValue(name, value) ? 1 : 0;
    } catch (...) {
        return 0;
    }
}

int qn_ipopt_num_option(qn_ipopt *ip, const char *name, double value)
{
    try {
        return ip->app->Options()->SetNumericValue(name, value) ? 1 : 0;
    } catch (...) {
        return 0;
    }
}

int qn_ipopt_solve(qn_ipopt *ip)
{
    Ipopt::ApplicationReturnStatus st;
    try {
        register_ma27(ip);
        bool same = ip->ready && same_structure(ip); /* a new algorithm builds everything */
        if (!same)
            ip->bounds = ip->s->bounds_version;
        ip->app->Options()->SetStringValue("warm_start_same_structure", same ? "yes" : "no");
        ip->ocp->start();
        if (ip->ready) {
            st = ip->app->ReOptimizeTNLP(ip->tnlp);
        } else {
            st = ip->app->Initialize();
            if (st == Ipopt::Solve_Succeeded)
                st = ip->app->OptimizeTNLP(ip->tnlp);
        }
    } catch (std::bad_alloc &) {
        st = Ipopt::Insufficient_Memory;
    } catch (...) {
        st = Ipopt::Unrecoverable_Exception;
    }
    ip->ready = built(st);
    ip->regular = (st == Ipopt::Solve_Succeeded || st == Ipopt::Solved_To_Acceptable_Level) && !ip->ocp->restored();
    return static_cast<int>(st);
}

void qn_ipopt_free(qn_ipopt *ip)
{
    try {
        delete ip;
    } catch (...) {
    }
}

} // extern "C"
