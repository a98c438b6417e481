/* The fake ADS target's native front end: reads on port 851 served without the interpreter.
 *
 * Touches: the client sockets it is given (recv and send on their descriptors) and memory of
 * its own. No Python object is touched while the interpreter lock is released.
 *
 * Front: one per server. The server's AMS NetId, whether the PLC port is served at all, and
 * a snapshot of the PLC memory ranges clients read again and again ("slots", keyed by index
 * group, offset and length), which the Python side publishes whenever it releases the
 * runtime lock after a PLC cycle or any request that may have changed the image. A slot
 * whose value could not be read is invalid.
 *
 * Link (_frontend_link.c): one per client connection. Its symbol handles (handle -> group, offset, size) as the
 * Python handle table gives them, the source NetId the Python side last found routed, and
 * ``pump``: receive, and answer every complete AMS/TCP frame that is a read (command 2) of a
 * valid slot, by index group/offset on PLC memory or by one of this link's handles, or a sum
 * read (0xF080) whose every sub-read is a valid slot; return (with the interpreter lock) the
 * bytes from the first frame that is anything else, incomplete or unusual in any way, for the
 * Python path to serve. ``sendall`` sends under the link's send lock, which every sender of
 * the connection takes, so that frames never interleave.
 *
 * Concurrency: slots, snapshot and handle maps change only under the front's mutex, which a
 * pump holds while it looks them up and copies the answer; it sends after releasing it.
 */
#include "_frontend.h"

/* --- Front ----------------------------------------------------------------------------- */

static int front_init(Front *self, PyObject *args, PyObject *kw) {
    Py_buffer net;
    if (!PyArg_ParseTuple(args, "y*", &net)) return -1;
    if (net.len != 6) {
        PyBuffer_Release(&net);
        PyErr_SetString(PyExc_ValueError, "an AMS NetId is 6 bytes");
        return -1;
    }
    memcpy(self->net_id, net.buf, 6);
    PyBuffer_Release(&net);
    return 0;
}

static PyObject *front_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
    Front *self = (Front *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    /* Priority inheritance: the PLC thread (real-time) publishes under this mutex; a reader
     * thread the OS preempted while holding it then runs at the PLC's priority until it lets
     * go, instead of keeping the PLC cycle (and the interpreter lock it holds) waiting for a
     * time slice among busy clients. */
    pthread_mutexattr_t attr;
    pthread_mutexattr_init(&attr);
    pthread_mutexattr_setprotocol(&attr, PTHREAD_PRIO_INHERIT);
    pthread_mutex_init(&self->mu, &attr);
    pthread_mutexattr_destroy(&attr);
    return (PyObject *)self;
}

static void front_dealloc(Front *self) {
    pthread_mutex_destroy(&self->mu);
    PyMem_RawFree(self->slots);
    PyMem_RawFree(self->table);
    PyMem_RawFree(self->snap);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

Slot *front_find(Front *f, uint32_t ig, uint32_t io, uint32_t len) {
    if (f->table == NULL) return NULL;
    uint32_t i = mix(ig, io, len) & f->tmask;
    for (;;) {
        uint32_t s = f->table[i];
        if (s == 0) return NULL;
        Slot *slot = &f->slots[s - 1];
        if (slot->ig == ig && slot->io == io && slot->len == len) return slot;
        i = (i + 1) & f->tmask;
    }
}

/* set_slots(keys): the ranges the snapshot holds from now on, in this order, all invalid. */
static PyObject *front_set_slots(Front *self, PyObject *arg) {
    PyObject *seq = PySequence_Fast(arg, "slots must be a sequence of (group, offset, length)");
    if (seq == NULL) return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    if (n > 1 << 20) {
        Py_DECREF(seq);
        PyErr_SetString(PyExc_ValueError, "too many slots");
        return NULL;
    }
    Slot *slots = PyMem_RawCalloc((size_t)n + 1, sizeof(Slot));
    uint32_t size = 16;
    while (size < 2 * (uint32_t)n + 2) size <<= 1;
    uint32_t *table = PyMem_RawCalloc(size, sizeof(uint32_t));
    if (slots == NULL || table == NULL) {
        PyMem_RawFree(slots);
        PyMem_RawFree(table);
        Py_DECREF(seq);
        return PyErr_NoMemory();
    }
    size_t off = 0;
    for (Py_ssize_t k = 0; k < n; k++) {
        unsigned long ig, io, len;
        if (!PyArg_ParseTuple(PySequence_Fast_GET_ITEM(seq, k), "kkk", &ig, &io, &len) ||
            ig > 0xFFFFFFFFul || io > 0xFFFFFFFFul || len > MAX_ANSWER) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "a slot out of range");
            PyMem_RawFree(slots);
            PyMem_RawFree(table);
            Py_DECREF(seq);
            return NULL;
        }
        slots[k] = (Slot){(uint32_t)ig, (uint32_t)io, (uint32_t)len, (uint32_t)off, 0, 0};
        off += len;
        if (off > 64u * 1024u * 1024u) {
            PyMem_RawFree(slots);
            PyMem_RawFree(table);
            Py_DECREF(seq);
            PyErr_SetString(PyExc_ValueError, "slots too large");
            return NULL;
        }
    }
    Py_DECREF(seq);
    uint8_t *snap = PyMem_RawCalloc(off + 1, 1);
    if (snap == NULL) {
        PyMem_RawFree(slots);
        PyMem_RawFree(table);
        return PyErr_NoMemory();
    }
    for (uint32_t k = 0; k < (uint32_t)n; k++) {
        uint32_t i = mix(slots[k].ig, slots[k].io, slots[k].len) & (size - 1);
        while (table[i] != 0) {
            Slot *other = &slots[table[i] - 1];
            if (other->ig == slots[k].ig && other->io == slots[k].io && other->len == slots[k].len)
                break; /* a duplicate key: the first one serves */
            i = (i + 1) & (size - 1);
        }
        if (table[i] == 0) table[i] = k + 1;
    }
    pthread_mutex_lock(&self->mu);
    Slot *old_slots = self->slots;
    uint32_t *old_table = self->table;
    uint8_t *old_snap = self->snap;
    self->slots = slots;
    self->nslots = (uint32_t)n;
    self->table = table;
    self->tmask = size - 1;
    self->snap = snap;
    self->snap_len = off;
    pthread_mutex_unlock(&self->mu);
    PyMem_RawFree(old_slots);
    PyMem_RawFree(old_table);
    PyMem_RawFree(old_snap);
    Py_RETURN_NONE;
}

/* publish(data, valid=None): every slot's bytes back to back; ``valid`` one byte per slot
 * (nonzero: the slot's bytes are its value), None when all are. */
static PyObject *front_publish(Front *self, PyObject *args) {
    Py_buffer data;
    PyObject *valid = Py_None;
    if (!PyArg_ParseTuple(args, "y*|O", &data, &valid)) return NULL;
    Py_buffer flags = {0};
    int have_flags = valid != Py_None;
    if (have_flags && PyObject_GetBuffer(valid, &flags, PyBUF_SIMPLE) < 0) {
        PyBuffer_Release(&data);
        return NULL;
    }
    pthread_mutex_lock(&self->mu);
    int ok = (size_t)data.len == self->snap_len && (!have_flags || flags.len == self->nslots);
    if (ok) {
        memcpy(self->snap, data.buf, self->snap_len);
        const uint8_t *v = have_flags ? (const uint8_t *)flags.buf : NULL;
        for (uint32_t k = 0; k < self->nslots; k++) self->slots[k].valid = v == NULL || v[k];
    }
    pthread_mutex_unlock(&self->mu);
    if (have_flags) PyBuffer_Release(&flags);
    PyBuffer_Release(&data);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "published bytes or flags do not match the slots");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* take_hits(): how often each slot was served since the last call. */
static PyObject *front_take_hits(Front *self, PyObject *unused) {
    pthread_mutex_lock(&self->mu);
    uint32_t n = self->nslots;
    unsigned long long *hits = PyMem_RawMalloc(sizeof(unsigned long long) * (n + 1));
    if (hits != NULL)
        for (uint32_t k = 0; k < n; k++) {
            hits[k] = self->slots[k].hits;
            self->slots[k].hits = 0;
        }
    pthread_mutex_unlock(&self->mu);
    if (hits == NULL) return PyErr_NoMemory();
    PyObject *out = PyList_New(n);
    for (uint32_t k = 0; out != NULL && k < n; k++) {
        PyObject *v = PyLong_FromUnsignedLongLong(hits[k]);
        if (v == NULL) Py_CLEAR(out);
        else PyList_SET_ITEM(out, k, v);
    }
    PyMem_RawFree(hits);
    return out;
}

static PyObject *front_set_enabled(Front *self, PyObject *arg) {
    int on = PyObject_IsTrue(arg);
    if (on < 0) return NULL;
    pthread_mutex_lock(&self->mu);
    self->enabled = on;
    pthread_mutex_unlock(&self->mu);
    Py_RETURN_NONE;
}

/* set_poll(ns): how long a link polls its socket for a client's next request (0: never). */
static PyObject *front_set_poll(Front *self, PyObject *arg) {
    long long ns = PyLong_AsLongLong(arg);
    if (ns == -1 && PyErr_Occurred()) return NULL;
    if (ns < 0 || ns > 10000000) {
        PyErr_SetString(PyExc_ValueError, "a poll window is 0 to 10 ms");
        return NULL;
    }
    __atomic_store_n(&self->poll_ns, (int64_t)ns, __ATOMIC_RELAXED);
    Py_RETURN_NONE;
}

static PyObject *front_bump_routes(Front *self, PyObject *unused) {
    pthread_mutex_lock(&self->mu);
    self->routes_version++;
    pthread_mutex_unlock(&self->mu);
    Py_RETURN_NONE;
}

static PyObject *front_get_served(Front *self, void *closure) {
    return PyLong_FromUnsignedLongLong(self->served);
}

static PyObject *front_get_routes_version(Front *self, void *closure) {
    return PyLong_FromUnsignedLongLong(self->routes_version);
}

static PyObject *front_get_polls(Front *self, void *closure) {
    return PyLong_FromUnsignedLongLong(__atomic_load_n(&self->polls, __ATOMIC_RELAXED));
}

static PyObject *front_get_poll_hits(Front *self, void *closure) {
    return PyLong_FromUnsignedLongLong(__atomic_load_n(&self->poll_hits, __ATOMIC_RELAXED));
}

static PyObject *front_get_poll_ns(Front *self, void *closure) {
    return PyLong_FromLongLong(__atomic_load_n(&self->poll_ns, __ATOMIC_RELAXED));
}

static PyObject *front_get_enabled(Front *self, void *closure) {
    return PyBool_FromLong(self->enabled);
}

static PyMethodDef front_methods[] = {
    {"set_slots", (PyCFunction)front_set_slots, METH_O, "the ranges of the snapshot"},
    {"publish", (PyCFunction)front_publish, METH_VARARGS, "the slots' bytes and validity"},
    {"take_hits", (PyCFunction)front_take_hits, METH_NOARGS, "reads served per slot"},
    {"set_enabled", (PyCFunction)front_set_enabled, METH_O, "serve port 851 natively or not"},
    {"bump_routes", (PyCFunction)front_bump_routes, METH_NOARGS, "forget routed sources"},
    {"set_poll", (PyCFunction)front_set_poll, METH_O, "poll window for a client's next request (ns)"},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef front_getset[] = {
    {"served", (getter)front_get_served, NULL, "requests answered natively", NULL},
    {"routes_version", (getter)front_get_routes_version, NULL, "route table changes", NULL},
    {"enabled", (getter)front_get_enabled, NULL, "whether port 851 is served natively", NULL},
    {"polls", (getter)front_get_polls, NULL, "times a link polled for a next request", NULL},
    {"poll_hits", (getter)front_get_poll_hits, NULL, "requests that came while polling", NULL},
    {"poll_ns", (getter)front_get_poll_ns, NULL, "the poll window (ns)", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

PyTypeObject FrontType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fakes.ads._frontend.Front",
    .tp_basicsize = sizeof(Front),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = front_new,
    .tp_init = (initproc)front_init,
    .tp_dealloc = (destructor)front_dealloc,
    .tp_methods = front_methods,
    .tp_getset = front_getset,
    .tp_doc = "the snapshot and settings shared by a server's links",
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_frontend", "native front end of the fake ADS target", -1, NULL,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__frontend(void) {
    if (PyType_Ready(&FrontType) < 0 || PyType_Ready(&LinkType) < 0 ||
        PyType_Ready(&WatchType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&FrontType);
    Py_INCREF(&LinkType);
    Py_INCREF(&WatchType);
    if (PyModule_AddObject(m, "Front", (PyObject *)&FrontType) < 0 ||
        PyModule_AddObject(m, "Link", (PyObject *)&LinkType) < 0 ||
        PyModule_AddObject(m, "Watch", (PyObject *)&WatchType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
