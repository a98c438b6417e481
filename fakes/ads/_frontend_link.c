/* The native front end's Link: one client connection's handles, route and pump (see
 * _frontend.c). Touches the connection's socket descriptor (recv, send) and its own memory. */
#include "_frontend.h"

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
    int64_t answered_ns; /* when the last native answer went out (0: none yet) */
    int64_t gap_ns;      /* from that answer to the client's next bytes */
} Link;

static PyObject *link_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
    Link *self = (Link *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    pthread_mutex_init(&self->send_mu, NULL);
    self->fd = -1;
    self->gap_ns = INT64_MAX;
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

/* Polling for the next request. On a virtual machine an idle core halts, and waking it for a
 * client's next request costs tens of microseconds, more than serving it: a link whose client
 * sent its last request within the poll window of the answer before (a client reading back to
 * back) polls the socket for that long after answering, yielding the core at every try to any
 * thread that wants it. One link polls at a time (the others wait in recv as usual), so a flood
 * of clients costs at most one core's spare time. Returns what recv returned, or -2 when the
 * window passed (or the link does not poll): the caller then waits in recv. */
static ssize_t poll_next(Link *self, uint8_t *buf, size_t len) {
    Front *f = self->front;
    int64_t window = __atomic_load_n(&f->poll_ns, __ATOMIC_RELAXED);
    if (window <= 0 || self->answered_ns == 0 || self->gap_ns >= window) return -2;
    int64_t until = self->answered_ns + window;
    if (monotonic_ns() >= until) return -2; /* (an answer of the Python path came between) */
    if (__atomic_exchange_n(&f->polling, 1, __ATOMIC_ACQUIRE)) return -2;
    __atomic_add_fetch(&f->polls, 1, __ATOMIC_RELAXED);
    ssize_t n;
    for (;;) {
        n = recv(self->fd, buf, len, MSG_DONTWAIT);
        if (n >= 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) break;
        if (monotonic_ns() >= until) {
            n = -2;
            break;
        }
        sched_yield();
    }
    __atomic_store_n(&f->polling, 0, __ATOMIC_RELEASE);
    if (n > 0) __atomic_add_fetch(&f->poll_hits, 1, __ATOMIC_RELAXED);
    return n;
}

/* pump(unboost=False): serve what can be served natively; returns the bytes from the first
 * frame that cannot (b"" at the end of the stream); OSError on a socket error. ``unboost``:
 * the thread runs with a real-time boost that it must leave, which it does once it released
 * the interpreter lock (priority.RequestBoost). */
static PyObject *link_pump(Link *self, PyObject *args) {
    int unboost = 0;
    if (!PyArg_ParseTuple(args, "|p", &unboost)) return NULL;
    if (self->front == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "link not initialised");
        return NULL;
    }
    size_t have = 0, rest = 0;
    int err = 0, eof = 0;
    Py_BEGIN_ALLOW_THREADS
    if (unboost) {
        struct sched_param ordinary = {0};
        sched_setscheduler(0, SCHED_OTHER, &ordinary); /* the nice level stays */
    }
    for (;;) {
        ssize_t n = poll_next(self, self->rbuf + have, RECV_BYTES - have);
        if (n == -2) n = recv(self->fd, self->rbuf + have, RECV_BYTES - have, 0);
        if (n > 0 && self->answered_ns != 0) self->gap_ns = monotonic_ns() - self->answered_ns;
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
            self->last_frame_ns = self->answered_ns = monotonic_ns();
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
    if (self->fd < 0) {
        failed = 1;
        err = EBADF;
    } else {
        failed = send_all(self->fd, data.buf, (size_t)data.len);
        if (failed) err = errno;
    }
    pthread_mutex_unlock(&self->send_mu);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&data);
    if (failed) {
        errno = err;
        return PyErr_SetFromErrno(PyExc_OSError);
    }
    Py_RETURN_NONE;
}

/* detach(): the socket is about to be closed: no send may use its descriptor any more (the
 * number could be reused by another connection's socket). */
static PyObject *link_detach(Link *self, PyObject *unused) {
    Py_BEGIN_ALLOW_THREADS
    pthread_mutex_lock(&self->send_mu);
    self->fd = -1;
    pthread_mutex_unlock(&self->send_mu);
    Py_END_ALLOW_THREADS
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
    {"pump", (PyCFunction)link_pump, METH_VARARGS, "serve reads; return what Python serves"},
    {"sendall", (PyCFunction)link_sendall, METH_O, "send under the link's send lock"},
    {"detach", (PyCFunction)link_detach, METH_NOARGS, "stop using the socket's descriptor"},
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

PyTypeObject LinkType = {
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
