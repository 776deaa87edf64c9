/* The runtime's Ipopt lock (quadnmpc.h, Threads): Ipopt 3.11 with sequential MUMPS keeps global
 * state, so the calls that enter it are serialized process-wide. This is the library's one piece
 * of process-wide state, by necessity: it guards a process-wide resource.
 *
 * The default lock is timed on CLOCK_MONOTONIC, so a solve waiting for another's to end gives up at
 * its own deadline (qn_solve's QN_FALLBACK_DEADLINE): a flag and a queue of waiters guarded by a
 * mutex, waited for on a condition variable whose clock is the monotonic one
 * (pthread_mutex_timedlock would wait on CLOCK_REALTIME, which a clock step moves). It is fair:
 * waiters queue in the order they came and an unlock hands the lock to the first of them, so a
 * solver re-solving in a tight loop cannot take it back before a solver that was already waiting
 * (a condition variable alone promises no order). A waiter whose deadline passes leaves the queue.
 * A firmware lock (qn_set_lock) has no timeout. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stddef.h>

#include "internal.h"

#if defined(__unix__) || defined(__APPLE__)
#include <pthread.h>
#include <time.h>
#include <unistd.h> /* _POSIX_CLOCK_SELECTION */

/* A thread waiting for the lock: a node on its own stack, queued under `guard`. */
typedef struct waiter {
    struct waiter *next;
    int granted; /* the lock was handed to this waiter by an unlock */
} waiter;

static pthread_mutex_t guard = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t released;
static pthread_once_t released_once = PTHREAD_ONCE_INIT;
static int held;              /* 1 while a call is inside Ipopt (guarded by `guard`, as is the queue) */
static waiter *first, *last;  /* the waiters, in the order they came */
static int monotonic_wait;    /* 1 when `released` waits on CLOCK_MONOTONIC */

static void init_released(void)
{
#if defined(_POSIX_CLOCK_SELECTION) && _POSIX_CLOCK_SELECTION >= 0
    pthread_condattr_t a;
    if (pthread_condattr_init(&a) == 0) {
        monotonic_wait = pthread_condattr_setclock(&a, CLOCK_MONOTONIC) == 0 && pthread_cond_init(&released, &a) == 0;
        pthread_condattr_destroy(&a);
    }
#endif
    if (!monotonic_wait)
        pthread_cond_init(&released, NULL);
}

/* A deadline this far after boot (31 years on the monotonic clock) is never reached: waited for
 * as none, since a timespec cannot hold every double (DBL_MAX would wrap to a time long past and
 * make the wait spin). */
#define NEVER_S 1e9

/* When a wait for `released` ends: `deadline` itself, or where the condition variable cannot wait on
 * the monotonic clock, 1 ms from now on its realtime clock (the caller's loop checks the deadline). */
static struct timespec wait_until(double deadline)
{
    struct timespec t;
    if (monotonic_wait) {
        t.tv_sec = (time_t)floor(deadline);
        t.tv_nsec = (long)((deadline - floor(deadline)) * 1e9);
        return t;
    }
    clock_gettime(CLOCK_REALTIME, &t);
    t.tv_nsec += 1000000;
    if (t.tv_nsec >= 1000000000) {
        t.tv_nsec -= 1000000000;
        ++t.tv_sec;
    }
    return t;
}

static void leave_queue(const waiter *me)
{
    waiter **at = &first, *before = NULL;
    while (*at != me) {
        before = *at;
        at = &(*at)->next;
    }
    *at = me->next;
    if (last == me)
        last = before;
}

/* Take the lock at once if it is free and nobody waits, else queue and wait until an unlock hands it
 * over or the monotonic clock passes `deadline` (INFINITY: no limit). */
static int default_lock_until(double deadline)
{
    waiter me = {NULL, 0};
    pthread_once(&released_once, init_released);
    pthread_mutex_lock(&guard);
    if (!held && !first) {
        held = 1;
        pthread_mutex_unlock(&guard);
        return 1;
    }
    if (last)
        last->next = &me;
    else
        first = &me;
    last = &me;
    if (!(deadline < NEVER_S))
        deadline = INFINITY;
    while (!me.granted && (!isfinite(deadline) || qn_monotonic_time() < deadline)) {
        if (isfinite(deadline)) {
            struct timespec until = wait_until(deadline);
            pthread_cond_timedwait(&released, &guard, &until);
        } else {
            pthread_cond_wait(&released, &guard);
        }
    }
    if (!me.granted)
        leave_queue(&me); /* gave up: the lock stays with its holder or goes to the next waiter */
    pthread_mutex_unlock(&guard);
    return me.granted;
}

/* Hand the lock to the first waiter (it stays held), or free it when nobody waits. */
static void default_unlock(void)
{
    pthread_mutex_lock(&guard);
    if (first) {
        waiter *next = first;
        first = next->next;
        if (!first)
            last = NULL;
        next->granted = 1;
        pthread_cond_broadcast(&released); /* the waiters are few: each checks its own flag */
    } else {
        held = 0;
    }
    pthread_mutex_unlock(&guard);
}
#else /* no pthreads: one thread of control, nothing to serialize */
static int default_lock_until(double deadline) { (void)deadline; return 1; }
static void default_unlock(void) {}
#endif

static struct {
    void (*lock)(void *);
    void (*unlock)(void *);
    void *ctx;
} firmware_lock = {NULL, NULL, NULL};

qn_status qn_set_lock(void (*lock)(void *ctx), void (*unlock)(void *ctx), void *ctx)
{
    if (!lock != !unlock)
        return QN_ERR_NULL;
    firmware_lock.lock = lock;
    firmware_lock.unlock = unlock;
    firmware_lock.ctx = lock ? ctx : NULL;
    return QN_OK;
}

int qn_ipopt_lock_until(double deadline)
{
    if (firmware_lock.lock) {
        firmware_lock.lock(firmware_lock.ctx);
        return 1;
    }
    return default_lock_until(deadline);
}

void qn_ipopt_lock(void) { qn_ipopt_lock_until(INFINITY); }

void qn_ipopt_unlock(void)
{
    if (firmware_lock.unlock)
        firmware_lock.unlock(firmware_lock.ctx);
    else
        default_unlock();
}
