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
 * Link: one per client connection. Its symbol handles (handle -> group, offset, size) as the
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
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <errno.h>
#include <pthread.h>
#include <stdint.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>

#define TCP_HEADER 6
#define AMS_HEADER 32
#define PORT_PLC 851
#define CMD_READ 2
#define CMD_READ_WRITE 9
#define FLAG_RESPONSE 0x0001
#define FLAGS_RESPONSE 0x0005
#define IG_VALBYHND 0xF005
#define IG_SUMUP_READ 0xF080
#define MAX_SUM 500
#define MAX_ANSWER (8u * 1024u * 1024u)
#define RECV_BYTES (64 * 1024)

static inline uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t rd32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void wr32(uint8_t *p, uint32_t v) {
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}

static int is_memory_group(uint32_t ig) { return ig == 0x4040 || ig == 0xF020 || ig == 0xF030; }

static int64_t monotonic_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static uint32_t mix(uint32_t a, uint32_t b, uint32_t c) {
    uint64_t h = (uint64_t)a * 0x9E3779B97F4A7C15ull;
    h ^= ((uint64_t)b + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull;
    h ^= ((uint64_t)c + 0x94D049BB133111EBull) * 0x94D049BB133111EBull;
    return (uint32_t)(h ^ (h >> 29) ^ (h >> 47));
}

/* --- Front ----------------------------------------------------------------------------- */

typedef struct {
    uint32_t ig, io, len, off;
    uint8_t valid;
    uint64_t hits;
} Slot;

typedef struct {
    PyObject_HEAD
    pthread_mutex_t mu;
    uint8_t net_id[6];
    int enabled;
    uint64_t routes_version;
    Slot *slots;
    uint32_t nslots;
    uint32_t *table; /* slot index + 1, 0 empty; open addressing, power-of-two size */
    uint32_t tmask;
    uint8_t *snap;
    size_t snap_len;
    unsigned long long served;
} Front;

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
    pthread_mutex_init(&self->mu, NULL);
    return (PyObject *)self;
}

static void front_dealloc(Front *self) {
    pthread_mutex_destroy(&self->mu);
    PyMem_RawFree(self->slots);
    PyMem_RawFree(self->table);
    PyMem_RawFree(self->snap);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* The slot of (ig, io, len), or NULL; the caller holds mu. */
static Slot *front_find(Front *f, uint32_t ig, uint32_t io, uint32_t len) {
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

static PyObject *front_get_enabled(Front *self, void *closure) {
    return PyBool_FromLong(self->enabled);
}

static PyMethodDef front_methods[] = {
    {"set_slots", (PyCFunction)front_set_slots, METH_O, "the ranges of the snapshot"},
    {"publish", (PyCFunction)front_publish, METH_VARARGS, "the slots' bytes and validity"},
    {"take_hits", (PyCFunction)front_take_hits, METH_NOARGS, "reads served per slot"},
    {"set_enabled", (PyCFunction)front_set_enabled, METH_O, "serve port 851 natively or not"},
    {"bump_routes", (PyCFunction)front_bump_routes, METH_NOARGS, "forget routed sources"},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef front_getset[] = {
    {"served", (getter)front_get_served, NULL, "requests answered natively", NULL},
    {"routes_version", (getter)front_get_routes_version, NULL, "route table changes", NULL},
    {"enabled", (getter)front_get_enabled, NULL, "whether port 851 is served natively", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject FrontType = {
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

/* --- Link ------------------------------------------------------------------------------ */

typedef struct {
    uint32_t handle; /* 0 empty, 1 deleted (neither is ever a handle: they start at 0x03000001) */
    uint32_t ig, io, size;
} HEntry;

typedef struct {
    PyObject_HEAD
    Front *front;
    int fd;
    uint32_t max_frame;
    pthread_mutex_t send_mu;
    HEntry *handles; /* under front->mu */
    uint32_t hmask, hused, hlive;
    uint8_t source[6];
    int routed;
    uint64_t routed_version;
    uint8_t *rbuf;
    uint8_t *wbuf;
    size_t wcap;
    unsigned long long frames;
    long long last_frame_ns;
} Link;

static PyObject *link_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
    Link *self = (Link *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    pthread_mutex_init(&self->send_mu, NULL);
    self->fd = -1;
    return (PyObject *)self;
}

static int link_init(Link *self, PyObject *args, PyObject *kw) {
    PyObject *front;
    int fd;
    unsigned long max_frame;
    if (!PyArg_ParseTuple(args, "O!ik", &FrontType, &front, &fd, &max_frame)) return -1;
    if (self->front != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "a link is initialised once");
        return -1;
    }
    self->rbuf = PyMem_RawMalloc(RECV_BYTES);
    if (self->rbuf == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    Py_INCREF(front);
    self->front = (Front *)front;
    self->fd = fd;
    self->max_frame = max_frame > 0xFFFFFFFFul ? 0xFFFFFFFFu : (uint32_t)max_frame;
    return 0;
}

static void link_dealloc(Link *self) {
    pthread_mutex_destroy(&self->send_mu);
    PyMem_RawFree(self->handles);
    PyMem_RawFree(self->rbuf);
    PyMem_RawFree(self->wbuf);
    Py_XDECREF(self->front);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* The entry of ``handle``; the caller holds front->mu. */
static HEntry *link_find(Link *l, uint32_t handle) {
    if (l->handles == NULL || handle < 2) return NULL;
    uint32_t i = mix(handle, 0, 0) & l->hmask;
    for (;;) {
        HEntry *e = &l->handles[i];
        if (e->handle == handle) return e;
        if (e->handle == 0) return NULL;
        i = (i + 1) & l->hmask;
    }
}

/* Rebuild the table at ``size`` entries (live entries only); the caller holds front->mu. */
static int link_rehash(Link *l, uint32_t size) {
    HEntry *table = PyMem_RawCalloc(size, sizeof(HEntry));
    if (table == NULL) return -1;
    for (uint32_t k = 0; l->handles != NULL && k <= l->hmask; k++) {
        HEntry *e = &l->handles[k];
        if (e->handle < 2) continue;
        uint32_t i = mix(e->handle, 0, 0) & (size - 1);
        while (table[i].handle != 0) i = (i + 1) & (size - 1);
        table[i] = *e;
    }
    PyMem_RawFree(l->handles);
    l->handles = table;
    l->hmask = size - 1;
    l->hused = l->hlive;
    return 0;
}

static PyObject *link_add_handle(Link *self, PyObject *args) {
    unsigned long handle, ig, io, size;
    if (!PyArg_ParseTuple(args, "kkkk", &handle, &ig, &io, &size)) return NULL;
    if (handle < 2 || handle > 0xFFFFFFFFul || ig > 0xFFFFFFFFul || io > 0xFFFFFFFFul ||
        size > 0xFFFFFFFFul) {
        PyErr_SetString(PyExc_ValueError, "a handle, group, offset or size out of range");
        return NULL;
    }
    Front *f = self->front;
    pthread_mutex_lock(&f->mu);
    int failed = 0;
    HEntry *e = link_find(self, (uint32_t)handle);
    if (e == NULL) {
        uint32_t size_now = self->handles == NULL ? 0 : self->hmask + 1;
        if (4 * (self->hused + 1) > 3 * size_now) {
            uint32_t want = 16;
            while (want < 4 * (self->hlive + 1)) want <<= 1;
            failed = link_rehash(self, want) < 0;
        }
        if (!failed) {
            uint32_t i = mix((uint32_t)handle, 0, 0) & self->hmask;
            while (self->handles[i].handle >= 2) i = (i + 1) & self->hmask;
            if (self->handles[i].handle == 0) self->hused++;
            e = &self->handles[i];
            e->handle = (uint32_t)handle;
            self->hlive++;
        }
    }
    if (!failed) {
        e->ig = (uint32_t)ig;
        e->io = (uint32_t)io;
        e->size = (uint32_t)size;
    }
    pthread_mutex_unlock(&f->mu);
    if (failed) return PyErr_NoMemory();
    Py_RETURN_NONE;
}

static PyObject *link_remove_handle(Link *self, PyObject *arg) {
    unsigned long handle = PyLong_AsUnsignedLong(arg);
    if (PyErr_Occurred()) return NULL;
    pthread_mutex_lock(&self->front->mu);
    HEntry *e = handle <= 0xFFFFFFFFul ? link_find(self, (uint32_t)handle) : NULL;
    if (e != NULL) {
        e->handle = 1;
        self->hlive--;
    }
    pthread_mutex_unlock(&self->front->mu);
    Py_RETURN_NONE;
}

static PyObject *link_clear_handles(Link *self, PyObject *unused) {
    pthread_mutex_lock(&self->front->mu);
    PyMem_RawFree(self->handles);
    self->handles = NULL;
    self->hmask = self->hused = self->hlive = 0;
    pthread_mutex_unlock(&self->front->mu);
    Py_RETURN_NONE;
}

/* allow_source(net_id, routes_version): frames from this source NetId are routed for this
 * link until the route table changes. */
static PyObject *link_allow_source(Link *self, PyObject *args) {
    Py_buffer net;
    unsigned long long version;
    if (!PyArg_ParseTuple(args, "y*K", &net, &version)) return NULL;
    if (net.len != 6) {
        PyBuffer_Release(&net);
        PyErr_SetString(PyExc_ValueError, "an AMS NetId is 6 bytes");
        return NULL;
    }
    pthread_mutex_lock(&self->front->mu);
    memcpy(self->source, net.buf, 6);
    self->routed = 1;
    self->routed_version = version;
    pthread_mutex_unlock(&self->front->mu);
    PyBuffer_Release(&net);
    Py_RETURN_NONE;
}

static int send_all(int fd, const uint8_t *p, size_t n) {
    while (n > 0) {
        ssize_t sent = send(fd, p, n, MSG_NOSIGNAL);
        if (sent < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        p += sent;
        n -= (size_t)sent;
    }
    return 0;
}

static int ensure_wbuf(Link *l, size_t n) {
    if (n <= l->wcap) return 0;
    size_t cap = l->wcap ? l->wcap : 4096;
    while (cap < n) cap *= 2;
    uint8_t *buf = PyMem_RawRealloc(l->wbuf, cap);
    if (buf == NULL) return -1;
    l->wbuf = buf;
    l->wcap = cap;
    return 0;
}

/* The answer frame (into wbuf) of the request ``body`` when it can be served from the
 * snapshot: its size, else 0. The caller holds front->mu. */
static size_t link_answer(Link *l, const uint8_t *body, uint32_t len) {
    Front *f = l->front;
    if (len < AMS_HEADER + 12 || !f->enabled) return 0;
    uint16_t port = rd16(body + 6), command = rd16(body + 16), flags = rd16(body + 18);
    if (port != PORT_PLC || (flags & FLAG_RESPONSE) || rd32(body + 20) != len - AMS_HEADER ||
        memcmp(body, f->net_id, 6) != 0)
        return 0;
    if (!l->routed || l->routed_version != f->routes_version || memcmp(body + 8, l->source, 6))
        return 0;
    const uint8_t *req = body + AMS_HEADER;
    Slot *one = NULL;
    uint32_t count = 0, data_len;
    if (command == CMD_READ) {
        if (len != AMS_HEADER + 12) return 0;
        uint32_t ig = rd32(req), io = rd32(req + 4), rlen = rd32(req + 8);
        if (ig == IG_VALBYHND) {
            HEntry *e = link_find(l, io);
            if (e == NULL) return 0;
            /* A longer buffer gets the symbol's bytes only, a shorter one its first bytes. */
            one = front_find(f, e->ig, e->io, rlen < e->size ? rlen : e->size);
        } else if (is_memory_group(ig)) {
            one = front_find(f, ig, io, rlen);
        }
        if (one == NULL || !one->valid) return 0;
        data_len = one->len;
    } else if (command == CMD_READ_WRITE) {
        if (len < AMS_HEADER + 16) return 0;
        uint32_t ig = rd32(req), rlen = rd32(req + 8), wlen = rd32(req + 12);
        count = rd32(req + 4);
        if (ig != IG_SUMUP_READ || count == 0 || count > MAX_SUM || wlen != len - AMS_HEADER - 16 ||
            wlen != 12 * count)
            return 0;
        uint64_t answer = 4ull * count;
        for (uint32_t k = 0; k < count; k++) {
            const uint8_t *item = req + 16 + 12 * k;
            uint32_t ig_k = rd32(item);
            if (!is_memory_group(ig_k)) return 0;
            Slot *s = front_find(f, ig_k, rd32(item + 4), rd32(item + 8));
            if (s == NULL || !s->valid) return 0;
            answer += s->len;
        }
        if (answer > rlen || answer > MAX_ANSWER) return 0;
        data_len = (uint32_t)answer;
    } else {
        return 0;
    }
    size_t total = TCP_HEADER + AMS_HEADER + 8 + (size_t)data_len;
    if (ensure_wbuf(l, total) < 0) return 0;
    uint8_t *w = l->wbuf;
    wr16(w, 0);
    wr32(w + 2, (uint32_t)(total - TCP_HEADER));
    uint8_t *h = w + TCP_HEADER;
    memcpy(h, body + 8, 8);     /* target: the request's source NetId and port */
    memcpy(h + 8, body, 6);     /* source: this target */
    wr16(h + 14, PORT_PLC);
    wr16(h + 16, command);
    wr16(h + 18, FLAGS_RESPONSE);
    wr32(h + 20, 8 + data_len);
    wr32(h + 24, 0);
    memcpy(h + 28, body + 28, 4); /* invoke id */
    uint8_t *d = h + AMS_HEADER;
    wr32(d, 0);
    wr32(d + 4, data_len);
    d += 8;
    if (one != NULL) {
        memcpy(d, f->snap + one->off, one->len);
        one->hits++;
    } else {
        memset(d, 0, 4 * (size_t)count); /* every sub-result 0 */
        uint8_t *p = d + 4 * (size_t)count;
        for (uint32_t k = 0; k < count; k++) {
            const uint8_t *item = req + 16 + 12 * k;
            Slot *s = front_find(f, rd32(item), rd32(item + 4), rd32(item + 8));
            memcpy(p, f->snap + s->off, s->len);
            p += s->len;
            s->hits++;
        }
    }
    f->served++;
    return total;
}

/* pump(): serve what can be served natively; returns the bytes from the first frame that
 * cannot (b"" at the end of the stream); OSError on a socket error. */
static PyObject *link_pump(Link *self, PyObject *unused) {
    if (self->front == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "link not initialised");
        return NULL;
    }
    size_t have = 0, rest = 0;
    int err = 0, eof = 0;
    Py_BEGIN_ALLOW_THREADS
    for (;;) {
        ssize_t n = recv(self->fd, self->rbuf + have, RECV_BYTES - have, 0);
        if (n < 0) {
            if (errno == EINTR) continue;
            err = errno;
            break;
        }
        if (n == 0) {
            eof = 1;
            break;
        }
        have += (size_t)n;
        size_t pos = 0;
        while (have - pos >= TCP_HEADER) {
            const uint8_t *frame = self->rbuf + pos;
            uint32_t flen = rd32(frame + 2);
            if (rd16(frame) != 0 || flen > self->max_frame || have - pos - TCP_HEADER < flen) break;
            pthread_mutex_lock(&self->front->mu);
            size_t answer = link_answer(self, frame + TCP_HEADER, flen);
            pthread_mutex_unlock(&self->front->mu);
            if (answer == 0) break;
            pthread_mutex_lock(&self->send_mu);
            int failed = send_all(self->fd, self->wbuf, answer);
            pthread_mutex_unlock(&self->send_mu);
            if (failed) {
                err = errno;
                break;
            }
            pos += TCP_HEADER + flen;
            self->frames++;
            self->last_frame_ns = monotonic_ns();
        }
        if (err) break;
        if (pos < have) {
            rest = have - pos;
            memmove(self->rbuf, self->rbuf + pos, rest);
            break;
        }
        have = 0;
    }
    Py_END_ALLOW_THREADS
    if (err) {
        errno = err;
        return PyErr_SetFromErrno(PyExc_OSError);
    }
    if (eof && rest == 0) return PyBytes_FromStringAndSize(NULL, 0);
    return PyBytes_FromStringAndSize((const char *)self->rbuf, (Py_ssize_t)rest);
}

/* sendall(data): all of ``data`` under the link's send lock, without the interpreter lock. */
static PyObject *link_sendall(Link *self, PyObject *arg) {
    Py_buffer data;
    if (PyObject_GetBuffer(arg, &data, PyBUF_SIMPLE) < 0) return NULL;
    int failed, err = 0;
    Py_BEGIN_ALLOW_THREADS
    pthread_mutex_lock(&self->send_mu);
    failed = send_all(self->fd, data.buf, (size_t)data.len);
    if (failed) err = errno;
    pthread_mutex_unlock(&self->send_mu);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&data);
    if (failed) {
        errno = err;
        return PyErr_SetFromErrno(PyExc_OSError);
    }
    Py_RETURN_NONE;
}

static PyObject *link_get_frames(Link *self, void *closure) {
    return PyLong_FromUnsignedLongLong(self->frames);
}

static PyObject *link_get_last_frame_ns(Link *self, void *closure) {
    return PyLong_FromLongLong(self->last_frame_ns);
}

static PyObject *link_get_handle_count(Link *self, void *closure) {
    return PyLong_FromUnsignedLong(self->hlive);
}

static PyMethodDef link_methods[] = {
    {"pump", (PyCFunction)link_pump, METH_NOARGS, "serve reads; return what Python serves"},
    {"sendall", (PyCFunction)link_sendall, METH_O, "send under the link's send lock"},
    {"add_handle", (PyCFunction)link_add_handle, METH_VARARGS, "handle, group, offset, size"},
    {"remove_handle", (PyCFunction)link_remove_handle, METH_O, "forget a handle"},
    {"clear_handles", (PyCFunction)link_clear_handles, METH_NOARGS, "forget every handle"},
    {"allow_source", (PyCFunction)link_allow_source, METH_VARARGS, "a routed source NetId"},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef link_getset[] = {
    {"frames", (getter)link_get_frames, NULL, "frames answered natively", NULL},
    {"last_frame_ns", (getter)link_get_last_frame_ns, NULL, "monotonic time of the last", NULL},
    {"handle_count", (getter)link_get_handle_count, NULL, "handles known", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject LinkType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fakes.ads._frontend.Link",
    .tp_basicsize = sizeof(Link),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = link_new,
    .tp_init = (initproc)link_init,
    .tp_dealloc = (destructor)link_dealloc,
    .tp_methods = link_methods,
    .tp_getset = link_getset,
    .tp_doc = "one client connection's native side",
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_frontend", "native front end of the fake ADS target", -1, NULL,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__frontend(void) {
    if (PyType_Ready(&FrontType) < 0 || PyType_Ready(&LinkType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&FrontType);
    Py_INCREF(&LinkType);
    if (PyModule_AddObject(m, "Front", (PyObject *)&FrontType) < 0 ||
        PyModule_AddObject(m, "Link", (PyObject *)&LinkType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
