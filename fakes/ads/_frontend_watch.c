/* The PLC clock's backup watch (fakes/ads/clock.py, CycleClock(backup=True)). Touches its own
 * memory only.
 *
 * The task thread marks each cycle it begins (``begin(due_ns)``) and the next cycle's time once
 * it ran one (``next(due_ns)``), with the interpreter lock held, as it is anyway. The backup
 * thread waits in ``wait(offset_ns, recheck_ns)`` without the interpreter lock until a cycle
 * has not been begun ``offset_ns`` after its time, and only then takes the lock (returns True)
 * to run it; None once ``stop()`` was called. While a cycle begun runs, it looks again every
 * ``recheck_ns``. So a backup on time never asks for the
 * interpreter lock while the task thread holds it for a cycle (a switch would make the task
 * wait for the backup's core). Its sleeps last at most ``MAX_SLEEP_NS``, so a stop is seen
 * within that time whatever the period.
 */
#include "_frontend.h"

#define MAX_SLEEP_NS 50000000LL

typedef struct {
    PyObject_HEAD
    int64_t next_due; /* when the next cycle is due (monotonic ns) */
    int64_t begun;    /* the due time of the last cycle begun */
    int stop;
} Watch;

static PyObject *watch_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
    Watch *self = (Watch *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    self->next_due = INT64_MAX;
    self->begun = INT64_MIN;
    return (PyObject *)self;
}

static int store_ns(int64_t *slot, PyObject *arg) {
    long long v = PyLong_AsLongLong(arg);
    if (v == -1 && PyErr_Occurred()) return -1;
    __atomic_store_n(slot, (int64_t)v, __ATOMIC_RELEASE);
    return 0;
}

static PyObject *watch_begin(Watch *self, PyObject *arg) {
    if (store_ns(&self->begun, arg) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *watch_next(Watch *self, PyObject *arg) {
    if (store_ns(&self->next_due, arg) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *watch_stop(Watch *self, PyObject *unused) {
    __atomic_store_n(&self->stop, 1, __ATOMIC_RELEASE);
    Py_RETURN_NONE;
}

static void sleep_until(int64_t at_ns) {
    struct timespec ts = {(time_t)(at_ns / 1000000000LL), (long)(at_ns % 1000000000LL)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}

static PyObject *watch_wait(Watch *self, PyObject *args) {
    long long offset, recheck;
    if (!PyArg_ParseTuple(args, "LL", &offset, &recheck)) return NULL;
    if (offset < 0 || recheck <= 0) {
        PyErr_SetString(PyExc_ValueError, "offset >= 0 and recheck > 0");
        return NULL;
    }
    if (recheck > MAX_SLEEP_NS) recheck = MAX_SLEEP_NS;
    int missed = 0;
    Py_BEGIN_ALLOW_THREADS
    while (!__atomic_load_n(&self->stop, __ATOMIC_ACQUIRE)) {
        int64_t due = __atomic_load_n(&self->next_due, __ATOMIC_ACQUIRE);
        int64_t now = monotonic_ns();
        if (due > INT64_MAX - offset || now < due + offset) {
            int64_t at = due > INT64_MAX - offset ? INT64_MAX : due + offset;
            sleep_until(at - now > MAX_SLEEP_NS ? now + MAX_SLEEP_NS : at);
            continue; /* (the next cycle's time may have moved meanwhile) */
        }
        if (__atomic_load_n(&self->begun, __ATOMIC_ACQUIRE) < due) {
            missed = 1;
            break;
        }
        sleep_until(now + recheck); /* begun, still running: its end moves next_due */
    }
    Py_END_ALLOW_THREADS
    if (!missed) Py_RETURN_NONE;
    Py_RETURN_TRUE;
}

static PyMethodDef watch_methods[] = {
    {"begin", (PyCFunction)watch_begin, METH_O, "the task began the cycle due at this time"},
    {"next", (PyCFunction)watch_next, METH_O, "the next cycle is due at this time"},
    {"stop", (PyCFunction)watch_stop, METH_NOARGS, "end every wait"},
    {"wait", (PyCFunction)watch_wait, METH_VARARGS, "until a cycle is missed (True) or stop"},
    {NULL, NULL, 0, NULL},
};

PyTypeObject WatchType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fakes.ads._frontend.Watch",
    .tp_basicsize = sizeof(Watch),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = watch_new,
    .tp_methods = watch_methods,
    .tp_doc = "what the PLC clock's backup thread waits on",
};
