/* The solver's memory: one block whose size is calculated, allocated once (or the caller's, for
 * qn_create_in) and carved up; create and free, each inside the Ipopt lock. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

/* ---- one block: calculate the size, allocate once, carve it up -------------------------------- */

#define ALIGN 16

static size_t aligned(size_t bytes) { return (bytes + ALIGN - 1) / ALIGN * ALIGN; }

static size_t block_size(const qn_sizes *z)
{
    size_t n = aligned(sizeof(qn_solver));
    n += aligned(sizeof(double) * (size_t)z->n_p);                              /* p */
    n += aligned(sizeof(double) * (size_t)(3 * z->n_w + z->n_g));              /* w, z_L, z_U, lam_g */
    n += aligned(sizeof(double) * (size_t)(2 * z->n_w + z->n_g));              /* plan, sol_lam_x, sol_lam_g */
    n += aligned(sizeof(double) * (size_t)(2 * z->n_w));                       /* lbw, ubw */
    n += aligned(sizeof(int) * (size_t)(2 * z->nnz_jac + 2 * z->nnz_hess));    /* triplets */
    n += aligned(sizeof(double *) * (size_t)z->sz_arg);
    n += aligned(sizeof(double *) * (size_t)z->sz_res);
    n += aligned(sizeof(qn_casadi_int) * (size_t)z->sz_iw);
    n += aligned(sizeof(double) * (size_t)z->sz_w);
    n += aligned(qn_layout_kkt_bytes(z));
    return n;
}

static void *carve(char **cursor, size_t bytes)
{
    void *p = *cursor;
    *cursor += aligned(bytes);
    return p;
}

static qn_solver *assign(void *block, const qn_sizes *z)
{
    char *c = block;
    qn_solver *s = carve(&c, sizeof(qn_solver));
    double *d;
    memset(s, 0, sizeof *s);
    s->sz = *z;
    s->p = carve(&c, sizeof(double) * (size_t)z->n_p);
    d = carve(&c, sizeof(double) * (size_t)(3 * z->n_w + z->n_g));
    s->w = d;
    s->z_L = d + z->n_w;
    s->z_U = d + 2 * z->n_w;
    s->lam_g = d + 3 * z->n_w;
    d = carve(&c, sizeof(double) * (size_t)(2 * z->n_w + z->n_g));
    s->plan = d;
    s->sol_lam_x = d + z->n_w;
    s->sol_lam_g = d + 2 * z->n_w;
    d = carve(&c, sizeof(double) * (size_t)(2 * z->n_w));
    s->lbw = d;
    s->ubw = d + z->n_w;
    s->jac_row = carve(&c, sizeof(int) * (size_t)(2 * z->nnz_jac + 2 * z->nnz_hess));
    s->jac_col = s->jac_row + z->nnz_jac;
    s->hess_row = s->jac_col + z->nnz_jac;
    s->hess_col = s->hess_row + z->nnz_hess;
    s->cas_arg = carve(&c, sizeof(double *) * (size_t)z->sz_arg);
    s->cas_res = carve(&c, sizeof(double *) * (size_t)z->sz_res);
    s->cas_iw = carve(&c, sizeof(qn_casadi_int) * (size_t)z->sz_iw);
    s->cas_w = carve(&c, sizeof(double) * (size_t)z->sz_w);
    s->kkt_work = qn_layout_kkt_work(z, carve(&c, qn_layout_kkt_bytes(z))); /* NULL: LDL's path always */
    if ((size_t)(c - (char *)block) != block_size(z)) /* the carving must use exactly the block */
        return NULL;
    return s;
}

/* ---- create / free ----------------------------------------------------------------------- */

static void destroy(qn_solver *s)
{
    void *block;
    if (!s)
        return;
    if (s->ipopt)
        qn_ipopt_free(s->ipopt);
    block = s->own_block; /* NULL in the caller's memory (qn_create_in): theirs to keep */
    free(block);
}

void qn_reset_plan(qn_solver *s)
{
    static const double zero[QN_NX] = {0};
    s->warm = 0;
    s->have_previous = 0;
    qn_layout_initial_guess(&s->sz, zero, s->problem->u_init, s->lbw, s->ubw, s->plan);
}

/* The checks of every create: the problem against this runtime, the options (NULL: the problem's). */
static qn_status checked(const qn_problem *problem, const qn_options **options, qn_sizes *z)
{
    memset(z, 0, sizeof *z);
    if (!qn_check_problem(problem, z))
        return QN_ERR_PROBLEM;
    if (!*options)
        *options = &problem->default_options;
    return qn_options_valid(*options) ? QN_OK : QN_ERR_OPTIONS;
}

/* A solver in `block` (block_size(z) bytes at an ALIGN boundary); own_block: the malloc'd block
 * that qn_free releases, or NULL for the caller's. On failure the block is left to the caller. */
static qn_status create_in(void *block, void *own_block, const qn_problem *problem, const qn_options *options,
                           const qn_sizes *z, qn_solver **solver)
{
    qn_solver *s = assign(block, z);
    qn_status rc;
    if (!s)
        return QN_ERR_ALLOC;
    s->own_block = own_block;
    s->problem = problem;
    s->options = *options;
    s->thread_clock = qn_thread_cpu_time() >= 0.0;
    /* the generated weights, T and model constants until qn_set_weights */
    memcpy(s->p + qn_layout_theta(z), problem->theta, QN_N_THETA * sizeof *s->p);
    memcpy(s->cold_start_gain, problem->cold_start_gain, sizeof s->cold_start_gain);
    memcpy(s->lbw, problem->lbw, sizeof(double) * (size_t)z->n_w);
    memcpy(s->ubw, problem->ubw, sizeof(double) * (size_t)z->n_w);
    qn_sparsity_triplets(problem->nlp_jac_g.sparsity_out(0), s->jac_row, s->jac_col);
    qn_sparsity_triplets(problem->nlp_hess_l.sparsity_out(0), s->hess_row, s->hess_col);
    qn_reset_plan(s);
    rc = qn_ipopt_create(s, &s->ipopt);
    if (rc != QN_OK)
        return rc;
    if (!qn_apply_options(s)) {
        qn_ipopt_free(s->ipopt);
        return QN_ERR_OPTIONS;
    }
    *solver = s;
    return QN_OK;
}

static qn_status create(const qn_problem *problem, const qn_options *options, qn_solver **solver)
{
    qn_sizes z;
    void *block;
    qn_status rc = checked(problem, &options, &z);
    if (rc != QN_OK)
        return rc;
    block = malloc(block_size(&z)); /* malloc's alignment is at least ALIGN on the targets we build for */
    if (!block)
        return QN_ERR_ALLOC;
    rc = create_in(block, block, problem, options, &z, solver);
    if (rc != QN_OK)
        free(block);
    return rc;
}

qn_status qn_create_status(const qn_problem *problem, const qn_options *options, qn_solver **solver)
{
    qn_status rc;
    if (!solver)
        return QN_ERR_NULL;
    *solver = NULL;
    if (!problem)
        return QN_ERR_NULL;
    qn_ipopt_lock();
    rc = create(problem, options, solver);
    qn_ipopt_unlock();
    return rc;
}

/* The caller's buffer may start anywhere: ALIGN - 1 bytes of slack let the block start aligned. */
qn_status qn_solver_size(const qn_problem *problem, const qn_options *options, size_t *bytes)
{
    qn_sizes z;
    qn_status rc;
    if (!problem || !bytes)
        return QN_ERR_NULL;
    rc = checked(problem, &options, &z);
    *bytes = rc == QN_OK ? block_size(&z) + ALIGN - 1 : 0;
    return rc;
}

qn_status qn_create_in(void *buf, size_t bytes, const qn_problem *problem, const qn_options *options,
                       qn_solver **solver)
{
    qn_sizes z;
    qn_status rc;
    char *block;
    if (!solver)
        return QN_ERR_NULL;
    *solver = NULL;
    if (!buf || !problem)
        return QN_ERR_NULL;
    rc = checked(problem, &options, &z);
    if (rc != QN_OK)
        return rc;
    if (bytes < block_size(&z) + ALIGN - 1)
        return QN_ERR_SIZE;
    block = (char *)buf + (ALIGN - (uintptr_t)buf % ALIGN) % ALIGN;
    qn_ipopt_lock();
    rc = create_in(block, NULL, problem, options, &z, solver);
    qn_ipopt_unlock();
    return rc;
}

qn_solver *qn_create(const qn_problem *problem, const qn_options *options)
{
    qn_solver *s = NULL;
    return qn_create_status(problem, options, &s) == QN_OK ? s : NULL;
}

void qn_free(qn_solver *s)
{
    if (!s)
        return;
    qn_ipopt_lock();
    destroy(s);
    qn_ipopt_unlock();
}
