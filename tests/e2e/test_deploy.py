"""deploy/: what can be checked on a build machine. Every key of the example configs is an option of the program's
--help and every option of --help is in the example (so they cannot drift apart); both programs start with the
example config and stop cleanly on SIGTERM; the systemd units pass `systemd-analyze verify` (when present); the
nginx example passes Debian's `nginx -t`."""
import json
import os
import re
import shutil
import subprocess

from harness import System, check, free_port, log, main, wait_until

DEPLOY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "deploy")


def help_options(binary):
    result = subprocess.run([binary, "--help"], capture_output=True, text=True, timeout=30)
    check(result.returncode == 0, f"{binary} --help exited {result.returncode}")
    return set(re.findall(r"^\s+--([a-z][a-z0-9_-]*)", result.stdout, re.M)) - {"help", "config"}


def gateway_keys(path):
    keys = set()
    for line in open(path):
        line = line.split("#", 1)[0].strip()
        if line:
            keys.add(line.split("=", 1)[0].strip())
    # commented-out optional keys count as explained
    for line in open(path):
        match = re.match(r"#\s*([a-z_]+)\s*=", line)
        if match:
            keys.add(match.group(1))
    return keys


async def test():
    async with System("deploy") as s:
        server_json = os.path.join(DEPLOY, "config", "rams-server.json")
        gateway_conf = os.path.join(DEPLOY, "config", "rams-gateway.conf")
        server_options = help_options(s.binaries["RAMS_SERVER"])
        server_keys = set(json.load(open(server_json)))
        # options left out of the example on purpose are explained in deploy/README.md's table of server keys
        explained = set(re.findall(r"^\| `([a-z][a-z-]*)` \|", open(os.path.join(DEPLOY, "README.md")).read(), re.M))
        check(server_keys <= server_options, f"rams-server.json keys not in --help: {sorted(server_keys - server_options)}")
        check(server_options <= server_keys | explained, f"server --help options neither in rams-server.json nor in "
              f"deploy/README.md: {sorted(server_options - server_keys - explained)}")
        gateway_options = help_options(s.binaries["RAMS_GATEWAY"])
        keys = gateway_keys(gateway_conf)
        # `token` is the flag form of token_file (visible in the process list): mentioned, not set
        check(keys - gateway_options == set(), f"rams-gateway.conf keys not in --help: {sorted(keys - gateway_options)}")
        check(gateway_options - keys <= {"token"}, f"--help options missing from rams-gateway.conf: "
              f"{sorted(gateway_options - keys - {'token'})}")
        log(f"config keys match --help: server {len(server_keys)}, gateway {len(keys)}")

        # The server starts from the example file (flags override the deployment paths).
        await s.start_server(["--config", server_json, "--web-root", s.path("web")])
        check(s.http("GET", "/healthz")[0] == 200, "healthz with the example config")
        status, _ = s.http("GET", "/api/v1/devices")
        check(status == 401, f"anonymous-viewer false in the example: GET /api/v1/devices without token -> {status}")
        # The example with this machine's paths in place of /etc and /var/lib (the gateway reads token_file while
        # parsing), every other line as it is.
        status_port = free_port()
        # the example's gateway_id, whose token the gateway must hold
        gateway_id = next(line.split("=", 1)[1].strip() for line in open(gateway_conf) if line.startswith("gateway_id"))
        local = {"server": f"ws://127.0.0.1:{s.server_port}/ws/gateway", "token_file": s.gateway_token_file(gateway_id),
                 "outbox": s.path("outbox.sqlite"), "status_listen": f"127.0.0.1:{status_port}"}
        lines = []
        for line in open(gateway_conf):
            key = line.split("=", 1)[0].strip()
            if key == "device":
                line = f"device = {s.path('dev', line.split('/')[-1].strip())}\n"
            elif key in local and not line.startswith("#"):
                line = f"{key} = {local[key]}\n"
            lines.append(line)
        local_conf = s.path("rams-gateway.conf")
        open(local_conf, "w").write("".join(lines))
        gateway = s.add("gateway", [s.binaries["RAMS_GATEWAY"], "--config", local_conf]).start()
        gateway.status_port = status_port
        await wait_until("the gateway to connect with the example config", 30,
                         lambda: s.gateway_status(gateway)["uplink"]["state"] == "connected")
        check(gateway.running(), f"gateway exited with the example config: {gateway.stderr_tail()}")
        check(await gateway.stop() == 0, "gateway exit status")
        check(await s.server.stop() == 0, "server exit status")

        analyze = shutil.which("systemd-analyze")
        if analyze:
            for unit in ("rams-server.service", "rams-gateway.service"):
                text = open(os.path.join(DEPLOY, "systemd", unit)).read()
                text = text.replace("/usr/local/bin/rams-server", s.binaries["RAMS_SERVER"])
                text = text.replace("/usr/local/bin/rams-gateway", s.binaries["RAMS_GATEWAY"])
                path = s.path(unit)
                open(path, "w").write(text)
                result = subprocess.run([analyze, "verify", path], capture_output=True, text=True, timeout=60)
                problems = [l for l in (result.stdout + result.stderr).splitlines() if unit in l]
                check(result.returncode == 0 and not problems, f"systemd-analyze verify {unit}: {problems or result.stderr}")
                log(f"systemd-analyze verify {unit}: ok")
        else:
            log("SKIPPED part: systemd-analyze not installed")
        # Debian's own nginx binary: installed, or unpacked (not installed as a service) by `./rams setup`.
        nginx = shutil.which("nginx") or os.environ.get("RAMS_NGINX")
        if nginx and os.access(nginx, os.X_OK):
            check_nginx(s, nginx)
        else:
            log("SKIPPED part: no nginx (./rams setup unpacks one), deploy/nginx/rams.conf not checked")


def check_nginx(s, nginx):
    """`nginx -t` of deploy/nginx/rams.conf as shipped, with only its certificate paths pointed at a throwaway
    self-signed pair (the shipped ones are certbot's)."""
    cert, key = s.path("tls.crt"), s.path("tls.key")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj",
                    "/CN=rams.example.org", "-keyout", key, "-out", cert], check=True, capture_output=True, timeout=60)
    text = open(os.path.join(DEPLOY, "nginx", "rams.conf")).read()
    for shipped, local in (("/etc/letsencrypt/live/rams.example.org/fullchain.pem", cert),
                           ("/etc/letsencrypt/live/rams.example.org/privkey.pem", key)):
        check(shipped in text, f"deploy/nginx/rams.conf no longer names {shipped}")
        text = text.replace(shipped, local)
    site = s.path("rams.conf")
    open(site, "w").write(text)
    prefix = s.path("nginx")
    os.makedirs(os.path.join(prefix, "logs"), exist_ok=True)
    conf = s.path("nginx.conf")
    temp_paths = "".join(f"{kind}_temp_path {prefix}/{kind};" for kind in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    open(conf, "w").write(f"pid {prefix}/nginx.pid;\nerror_log stderr;\nevents {{}}\n"
                          f"http {{ access_log off; {temp_paths} include {site}; }}\n")
    result = subprocess.run([nginx, "-t", "-q", "-e", "stderr", "-p", prefix, "-c", conf],
                            capture_output=True, text=True, timeout=60)
    check(result.returncode == 0, f"nginx -t of deploy/nginx/rams.conf failed: {result.stderr.strip()}")
    log(f"nginx -t of deploy/nginx/rams.conf: ok ({nginx})")

main(test)
