"""Start, stop and describe the team servers on 127.0.0.1: PostgreSQL, an S3 store and MLflow.

This is the shared setup of docs/team.md brought up on one machine, for trying it out and for the
tests in tests/team/: PostgreSQL (Debian's server binaries, a cluster `initdb`-ed into the state
folder) as MLflow's backend store, moto in server mode as the S3-compatible store for the DVC
remote and for MLflow's artifacts, and `mlflow server` proxying artifacts to that bucket (so
clients need only MLFLOW_TRACKING_URI, never S3 credentials).

Every server is started in its own session and stopped by the PID recorded in `state.json`
(uvicorn workers go with MLflow's process group). Nothing is written into the repository.

    python scripts/team/servers.py start [--dir DIR]   # prints the `export` lines on success
    python scripts/team/servers.py env   [--dir DIR]   # the same lines again
    python scripts/team/servers.py stop  [--dir DIR]
    python scripts/team/servers.py status [--dir DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import json
import os
import pwd
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import asdict, dataclass, field
from pathlib import Path

DEFAULT_DIR = Path(os.environ.get("UNIEXO_TEAM_DIR", f"/tmp/uniexo-team-{os.getuid()}"))
HOST = "127.0.0.1"
BUCKET = "uniexo"
REGION = "us-east-1"


class ServerError(RuntimeError):
    """A server could not be installed, started or reached; the message says which and why."""


@dataclass
class Proc:
    name: str
    pid: int
    marker: str  # a word of its command line, so a reused PID is never signalled
    group: bool  # signal the whole process group (uvicorn workers)
    stop_signal: int = signal.SIGTERM


@dataclass
class State:
    dir: str
    pg_port: int
    s3_port: int
    mlflow_port: int
    pg_password: str
    # moto accepts any key pair: a fresh one per setup, so none is ever in the repository.
    s3_key_id: str = field(default_factory=lambda: "uniexo" + secrets.token_hex(6))
    s3_secret: str = field(default_factory=lambda: secrets.token_hex(16))
    bucket: str = BUCKET
    procs: list[Proc] = field(default_factory=list)

    @property
    def postgres_uri(self) -> str:
        # SQLAlchemy 2.1 defaults `postgresql://` to psycopg 3: name the driver we install (psycopg2).
        return f"postgresql+psycopg2://uniexo:{self.pg_password}@{HOST}:{self.pg_port}/mlflow"

    @property
    def s3_endpoint(self) -> str:
        return f"http://{HOST}:{self.s3_port}"

    @property
    def tracking_uri(self) -> str:
        return f"http://{HOST}:{self.mlflow_port}"

    @property
    def dvc_remote_url(self) -> str:
        return f"s3://{self.bucket}/dvc"

    def env(self) -> dict[str, str]:
        """Environment for clients: MLflow, DVC's S3 remote (credentials only from here)."""
        return {
            "MLFLOW_TRACKING_URI": self.tracking_uri,
            "AWS_ACCESS_KEY_ID": self.s3_key_id,
            "AWS_SECRET_ACCESS_KEY": self.s3_secret,
            "AWS_DEFAULT_REGION": REGION,
            "UNIEXO_S3_ENDPOINT": self.s3_endpoint,
            "UNIEXO_DVC_REMOTE_URL": self.dvc_remote_url,
        }

    def save(self) -> None:
        path = Path(self.dir) / "state.json"
        path.write_text(json.dumps(asdict(self), indent=2) + "\n")
        path.chmod(0o600)  # holds the database password

    @classmethod
    def load(cls, directory: Path) -> "State":
        path = directory / "state.json"
        if not path.exists():
            raise ServerError(f"{path}: no team servers recorded here (run `servers.py start` first)")
        data = json.loads(path.read_text())
        data["procs"] = [Proc(**p) for p in data.get("procs", [])]
        return cls(**data)


# -- process helpers ------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _alive(proc: Proc) -> bool:
    try:
        cmdline = Path(f"/proc/{proc.pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        stat = Path(f"/proc/{proc.pid}/stat").read_text()
    except OSError:
        return False
    state = stat.rsplit(")", 1)[1].split()[0]
    if state == "Z":  # our own exited child: reap it
        with contextlib.suppress(ChildProcessError):
            os.waitpid(proc.pid, os.WNOHANG)
        return False
    # The command line reads empty for a moment while a script's interpreter is exec'd.
    return not cmdline.strip() or proc.marker in cmdline


def stop_proc(proc: Proc, timeout: float = 20.0) -> None:
    """Signal one recorded server (and its group), wait, then SIGKILL what is left."""
    if not _alive(proc):
        return
    send = os.killpg if proc.group else os.kill
    with contextlib.suppress(ProcessLookupError):
        send(proc.pid, proc.stop_signal)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not _alive(proc):
            return
        time.sleep(0.1)
    with contextlib.suppress(ProcessLookupError):
        send(proc.pid, signal.SIGKILL)
    while _alive(proc):
        time.sleep(0.1)


def _spawn(cmd: list[str], log: Path, *, env: dict[str, str] | None = None, user: str | None = None) -> int:
    with open(log, "ab") as out:
        popen = subprocess.Popen(  # noqa: S603 - fixed argument lists
            cmd,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            user=user,
            group=pwd.getpwnam(user).pw_gid if user else None,
        )
    return popen.pid


def _wait_until(check, what: str, log: Path, proc: Proc, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return
        if not _alive(proc):
            raise ServerError(f"{what} exited during start-up; last log lines ({log}):\n{_tail(log)}")
        time.sleep(0.2)
    stop_proc(proc)
    raise ServerError(f"{what} did not answer within {timeout:.0f} s; last log lines ({log}):\n{_tail(log)}")


def _tail(log: Path, lines: int = 15) -> str:
    try:
        return "\n".join(log.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


def _http_ok(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=2) as resp:  # noqa: S310 - loopback only
            return resp.status < 500
    except urllib.error.HTTPError as err:
        return err.code < 500
    except OSError:
        return False


# -- PostgreSQL -----------------------------------------------------------------------------------


def postgres_bindir() -> Path:
    """Debian installs the server under /usr/lib/postgresql/<major>/bin; take the newest."""
    env = os.environ.get("UNIEXO_PG_BINDIR")
    candidates = [Path(env)] if env else []
    candidates += sorted(
        (Path(p).parent for p in glob.glob("/usr/lib/postgresql/*/bin/postgres")),
        key=lambda p: int(p.parent.name) if p.parent.name.isdigit() else 0,
        reverse=True,
    )
    if shutil.which("postgres"):
        candidates.append(Path(shutil.which("postgres")).parent)
    for c in candidates:
        if (c / "postgres").exists() and (c / "initdb").exists():
            return c
    raise ServerError(
        "PostgreSQL server binaries not found (looked in $UNIEXO_PG_BINDIR, /usr/lib/postgresql/*/bin, $PATH): "
        "install them with `apt-get install -y postgresql` (see .ci/team-setup.sh)"
    )


def _pg_user() -> str | None:
    """initdb and postgres refuse to run as root: run them as the `postgres` system user then."""
    if os.geteuid() != 0:
        return None
    try:
        pwd.getpwnam("postgres")
    except KeyError as err:
        raise ServerError("running as root but there is no `postgres` user to run the database as") from err
    return "postgres"


def start_postgres(state: State, *, durable: bool) -> Proc:
    import psycopg2

    bindir = postgres_bindir()
    user = _pg_user()
    base = Path(state.dir) / "pg"
    data = base / "data"
    base.mkdir(parents=True, exist_ok=True)
    if user:
        uid, gid = pwd.getpwnam(user).pw_uid, pwd.getpwnam(user).pw_gid
        os.chown(base, uid, gid)
    log = Path(state.dir) / "postgres.log"
    if not (data / "PG_VERSION").exists():
        pwfile = base / "pwfile"
        pwfile.write_text(state.pg_password + "\n")
        if user:
            os.chown(pwfile, uid, gid)
        pwfile.chmod(0o600)
        cmd = [
            str(bindir / "initdb"),
            "-D",
            str(data),
            "-U",
            "uniexo",
            f"--pwfile={pwfile}",
            "-E",
            "UTF8",
            "--auth-local=trust",
            "--auth-host=scram-sha-256",
            "--no-instructions",
        ]
        res = subprocess.run(cmd, capture_output=True, text=True, user=user, group=gid if user else None)  # noqa: S603
        pwfile.unlink()
        if res.returncode != 0:
            raise ServerError(f"initdb failed ({' '.join(cmd)}):\n{res.stdout}\n{res.stderr}")
    cmd = [
        str(bindir / "postgres"),
        "-D",
        str(data),
        "-p",
        str(state.pg_port),
        "-k",
        str(base),
        "-c",
        f"listen_addresses={HOST}",
    ]
    if not durable:  # throw-away test cluster: no fsync, fewer seconds per commit
        cmd += ["-c", "fsync=off", "-c", "synchronous_commit=off", "-c", "full_page_writes=off"]
    # SIGINT is PostgreSQL's "fast" shutdown: it does not wait for clients to disconnect.
    proc = Proc("postgres", _spawn(cmd, log, user=user), marker="postgres", group=False, stop_signal=signal.SIGINT)

    def ready() -> bool:
        try:
            psycopg2.connect(
                host=HOST,
                port=state.pg_port,
                user="uniexo",
                password=state.pg_password,
                dbname="postgres",
                connect_timeout=2,
            ).close()
            return True
        except psycopg2.OperationalError:
            return False

    _wait_until(ready, "PostgreSQL", log, proc, timeout=60)
    conn = psycopg2.connect(host=HOST, port=state.pg_port, user="uniexo", password=state.pg_password, dbname="postgres")
    conn.autocommit = True
    with conn.cursor() as cur:
        cur.execute("SELECT 1 FROM pg_database WHERE datname = 'mlflow'")
        if cur.fetchone() is None:
            cur.execute("CREATE DATABASE mlflow")
    conn.close()
    return proc


# -- S3 (moto) ------------------------------------------------------------------------------------


def start_s3(state: State) -> Proc:
    try:
        import moto.server  # noqa: F401
    except ImportError as err:
        raise ServerError("moto[server] is not installed in this Python: pip install 'moto[server]==5.2.1'") from err
    log = Path(state.dir) / "s3.log"
    cmd = [sys.executable, "-m", "moto.server", "-H", HOST, "-p", str(state.s3_port)]
    proc = Proc("s3", _spawn(cmd, log), marker="moto.server", group=True)
    _wait_until(lambda: _http_ok(f"{state.s3_endpoint}/moto-api/"), "S3 server (moto)", log, proc, timeout=60)
    s3 = s3_client(state)
    existing = {b["Name"] for b in s3.list_buckets().get("Buckets", [])}
    if state.bucket not in existing:
        s3.create_bucket(Bucket=state.bucket)
    return proc


def s3_client(state: State):
    import boto3

    return boto3.client(
        "s3",
        endpoint_url=state.s3_endpoint,
        aws_access_key_id=state.s3_key_id,
        aws_secret_access_key=state.s3_secret,
        region_name=REGION,
    )


# -- MLflow ---------------------------------------------------------------------------------------


def start_mlflow(
    state: State, *, port: int | None = None, s3_endpoint: str | None = None, name: str = "mlflow"
) -> Proc:
    """MLflow on the PostgreSQL store, proxying artifacts to the bucket (another port/S3 for tests)."""
    port = port or state.mlflow_port
    log = Path(state.dir) / f"{name}.log"
    mlflow_bin = Path(sys.executable).parent / "mlflow"
    cmd = [
        str(mlflow_bin if mlflow_bin.exists() else "mlflow"),
        "server",
        "--backend-store-uri",
        state.postgres_uri,
        "--artifacts-destination",
        f"s3://{state.bucket}/mlflow",
        "--host",
        HOST,
        "--port",
        str(port),
        "--workers",
        "1",
    ]
    env = dict(
        os.environ,
        AWS_ACCESS_KEY_ID=state.s3_key_id,
        AWS_SECRET_ACCESS_KEY=state.s3_secret,
        AWS_DEFAULT_REGION=REGION,
        MLFLOW_S3_ENDPOINT_URL=s3_endpoint or state.s3_endpoint,
    )
    env.pop("MLFLOW_TRACKING_URI", None)
    # MLflow 3's job runner (GenAI scoring, trace archival) is 9 more Python processes: not needed
    # for stage runs, and on a 2-core machine it costs seconds at start and stop.
    env.setdefault("MLFLOW_SERVER_ENABLE_JOB_EXECUTION", "false")
    proc = Proc(name, _spawn(cmd, log, env=env), marker="mlflow", group=True)
    # First start against an empty database runs all schema migrations: allow for it.
    _wait_until(lambda: _http_ok(f"http://{HOST}:{port}/health"), "MLflow server", log, proc, timeout=180)
    return proc


# -- whole setup ----------------------------------------------------------------------------------


def start(
    directory: Path = DEFAULT_DIR,
    *,
    pg_port: int | None = None,
    s3_port: int | None = None,
    mlflow_port: int | None = None,
    durable: bool = True,
    log=print,
) -> State:
    """Start PostgreSQL, the S3 store and MLflow (in that order); on failure stop what started."""
    directory = Path(directory).resolve()
    if (directory / "state.json").exists():
        old = State.load(directory)
        if any(_alive(p) for p in old.procs):
            raise ServerError(
                f"{directory}: team servers already running (pids {[p.pid for p in old.procs]}); stop them first"
            )
        password = old.pg_password  # the cluster on disk keeps its password
    else:
        password = secrets.token_hex(12)
    directory.mkdir(parents=True, exist_ok=True)
    directory.chmod(0o755)  # the postgres user must reach its data folder inside
    state = State(str(directory), pg_port or free_port(), s3_port or free_port(), mlflow_port or free_port(), password)
    try:
        for name, starter in (
            ("postgres", lambda: start_postgres(state, durable=durable)),
            ("s3", lambda: start_s3(state)),
            ("mlflow", lambda: start_mlflow(state)),
        ):
            t0 = time.monotonic()
            state.procs.append(starter())
            state.save()
            log(f"started {name} (pid {state.procs[-1].pid}) in {time.monotonic() - t0:.1f} s")
    except BaseException:
        stop(state)
        raise
    return state


def stop(state: State) -> None:
    for proc in reversed(state.procs):
        stop_proc(proc)
    state.procs = []
    if Path(state.dir).exists():
        state.save()


def export_lines(state: State) -> str:
    return "\n".join(f"export {k}={v}" for k, v in state.env().items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["start", "stop", "env", "status"])
    parser.add_argument("--dir", type=Path, default=DEFAULT_DIR, help=f"state folder (default {DEFAULT_DIR})")
    parser.add_argument("--pg-port", type=int, default=int(os.environ.get("UNIEXO_PG_PORT", 55432)))
    parser.add_argument("--s3-port", type=int, default=int(os.environ.get("UNIEXO_S3_PORT", 59000)))
    parser.add_argument("--mlflow-port", type=int, default=int(os.environ.get("UNIEXO_MLFLOW_PORT", 5000)))
    args = parser.parse_args(argv)
    try:
        if args.command == "start":
            state = start(
                args.dir,
                pg_port=args.pg_port,
                s3_port=args.s3_port,
                mlflow_port=args.mlflow_port,
                log=lambda m: print(m, file=sys.stderr),
            )
            print(export_lines(state))
        elif args.command == "stop":
            stop(State.load(args.dir.resolve()))
            print(f"stopped the team servers of {args.dir}", file=sys.stderr)
        elif args.command == "env":
            print(export_lines(State.load(args.dir.resolve())))
        else:
            state = State.load(args.dir.resolve())
            for p in state.procs:
                print(f"{p.name}: pid {p.pid} {'running' if _alive(p) else 'not running'}")
            if not state.procs:
                print("no servers running")
    except ServerError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
