"""A private PostgreSQL cluster (and HAProxy) for the server tests.

initdb into a temporary directory, run as an unprivileged user (as `nobody` when the
tests run as root, as on CI), listening on a free loopback port and a socket in the
temporary directory only; stopped and removed afterwards. Needs Debian's postgresql
(and haproxy for the node tests); tests/install-deps.sh installs them.
"""
import glob
import os
import pwd
import shutil
import signal
import socket
import subprocess
import tempfile
import time


SKIP = 77  # ctest SKIP_RETURN_CODE


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def pg_bindir():
    for d in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True):
        if os.path.exists(os.path.join(d, "initdb")):
            return d
    found = shutil.which("initdb")
    return os.path.dirname(found) if found else None


def tvsim_has_pg(tvsim):
    """True when this tvsim was built with the PostgreSQL store (libpq)."""
    r = subprocess.run([tvsim, "serve", "--help"], capture_output=True, text=True, timeout=30)
    return "postgresql" in r.stdout.split("backends in this build:")[-1]


class Cluster:
    def __init__(self):
        self.bindir = pg_bindir()
        if not self.bindir:
            raise RuntimeError("PostgreSQL server programs (initdb) not found: install Debian's "
                               "postgresql package (tests/install-deps.sh)")
        self.tmp = tempfile.mkdtemp(prefix="tvsim-pg-")
        self.data = os.path.join(self.tmp, "data")
        self.log = os.path.join(self.tmp, "postgres.log")
        self.port = free_port()
        self.user = None
        self.dbs = {}
        if os.geteuid() == 0:
            self.user = pwd.getpwnam("nobody")
            os.chown(self.tmp, self.user.pw_uid, self.user.pw_gid)
        os.chmod(self.tmp, 0o755)

    def _demote(self):
        if self.user:
            os.setgid(self.user.pw_gid)
            os.setuid(self.user.pw_uid)

    def _run(self, prog, *args, check=True, timeout=120):
        env = dict(os.environ, LC_ALL="C", HOME=self.tmp)
        return subprocess.run([os.path.join(self.bindir, prog)] + list(args), cwd=self.tmp,
                              env=env, preexec_fn=self._demote, capture_output=True, text=True,
                              check=check, timeout=timeout)

    def init(self):
        self._run("initdb", "-D", self.data, "-U", "tvsim", "--auth=trust", "-E", "UTF8",
                  "--no-sync")
        return self.start()

    def start(self):
        opts = ("-c listen_addresses=127.0.0.1 -p %d -k %s -c fsync=off "
                "-c synchronous_commit=off -c full_page_writes=off -c max_connections=200"
                % (self.port, self.tmp))
        self._run("pg_ctl", "-D", self.data, "-l", self.log, "-w", "-t", "120", "-o", opts,
                  "start")
        return self

    def stop(self, mode="fast"):
        self._run("pg_ctl", "-D", self.data, "-m", mode, "-w", "-t", "120", "stop", check=False)

    def uri(self, db):
        return "postgresql://tvsim@127.0.0.1:%d/%s" % (self.port, db)

    def psql(self, db, sql):
        r = self._run("psql", "-h", "127.0.0.1", "-p", str(self.port), "-U", "tvsim", "-d", db,
                      "-At", "-v", "ON_ERROR_STOP=1", "-c", sql)
        return r.stdout

    def database(self, key):
        """A fresh database per key (one per data directory: a restart reuses it)."""
        if key not in self.dbs:
            name = "t%d" % (len(self.dbs) + 1)
            self.psql("postgres", "CREATE DATABASE %s" % name)
            self.dbs[key] = name
        return self.dbs[key]

    def cleanup(self):
        self.stop("immediate")
        shutil.rmtree(self.tmp, ignore_errors=True)


class HAProxy:
    """Debian's haproxy with a configuration file (foreground, loopback only)."""

    def __init__(self, config_text):
        self.exe = shutil.which("haproxy") or "/usr/sbin/haproxy"
        if not os.path.exists(self.exe):
            raise RuntimeError("haproxy not found: install Debian's haproxy package "
                               "(tests/install-deps.sh)")
        self.tmp = tempfile.mkdtemp(prefix="tvsim-haproxy-")
        self.cfg = os.path.join(self.tmp, "haproxy.cfg")
        with open(self.cfg, "w") as f:
            f.write(config_text)
        self.proc = None

    def start(self, port, timeout=60):
        self.log = open(os.path.join(self.tmp, "haproxy.log"), "wb")
        self.proc = subprocess.Popen([self.exe, "-db", "-f", self.cfg], stdout=self.log,
                                     stderr=subprocess.STDOUT)
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError("haproxy exited: %s" % self.output())
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                return self
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("haproxy did not listen on %d" % port)

    def output(self):
        try:
            with open(os.path.join(self.tmp, "haproxy.log"), errors="replace") as f:
                return f.read()
        except OSError:
            return ""

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self.tmp, ignore_errors=True)
