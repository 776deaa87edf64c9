/* The runtime's Ipopt lock (quadnmpc.h, Threads): Ipopt 3.11 with sequential MUMPS keeps global
 * state, so the calls that enter it are serialized process-wide. This is the library's one piece
 * of process-wide state, by necessity: it guards a process-wide resource. */
#include <stddef.h>

#include "internal.h"

#if defined(__unix__) || defined(__APPLE__)
#include <pthread.h>
static pthread_mutex_t default_mutex = PTHREAD_MUTEX_INITIALIZER;
static void default_lock(void *ctx) { pthread_mutex_lock((pthread_mutex_t *)ctx); }
static void default_unlock(void *ctx) { pthread_mutex_unlock((pthread_mutex_t *)ctx); }
#define DEFAULT_CTX ((void *)&default_mutex)
#else /* no pthreads: one thread of control, nothing to serialize */
static void default_lock(void *ctx) { (void)ctx; }
static void default_unlock(void *ctx) { (void)ctx; }
#define DEFAULT_CTX NULL
#endif

static struct {
    void (*lock)(void *);
    void (*unlock)(void *);
    void *ctx;
} ipopt_lock = {default_lock, default_unlock, DEFAULT_CTX};

qn_status qn_set_lock(void (*lock)(void *ctx), void (*unlock)(void *ctx), void *ctx)
{
    if (!lock != !unlock)
        return QN_ERR_NULL;
    ipopt_lock.lock = lock ? lock : default_lock;
    ipopt_lock.unlock = unlock ? unlock : default_unlock;
    ipopt_lock.ctx = lock ? ctx : DEFAULT_CTX;
    return QN_OK;
}

void qn_ipopt_lock(void) { ipopt_lock.lock(ipopt_lock.ctx); }

void qn_ipopt_unlock(void) { ipopt_lock.unlock(ipopt_lock.ctx); }
