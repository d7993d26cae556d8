#!/usr/bin/env bash
# CPython 3.13, the Python Colab runs, from Debian 13 (trixie)'s own packages, unpacked into the private
# folder $1 without touching the system: the interpreter is pointed at trixie's loader and library folders
# (patchelf), so it runs beside this machine's older C library. The Debian archive is the one this machine's
# apt already uses, with the trixie suite. Prints the interpreter's path; a second call reuses the folder.
set -euo pipefail
dest=$(realpath -m "${1:?usage: python313.sh FOLDER}")
python="$dest/usr/bin/python3.13"
if [ -x "$python" ] && "$python" -c "import ssl, sqlite3, ctypes, venv" 2>/dev/null; then
    echo "$python"
    exit 0
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
archive=$({ grep -h -o -E 'https?://[^ ]+/debian/?( |$)' /etc/apt/sources.list.d/*.sources /etc/apt/sources.list \
           2>/dev/null || true; } | head -n 1 | tr -d ' ')
[ -n "$archive" ] || { echo "no Debian archive in this machine's apt sources" >&2; exit 1; }
mkdir -p "$work/lists/partial" "$work/cache/archives/partial" "$dest"
echo "deb [trusted=yes] $archive trixie main" > "$work/sources.list"
apt_opts=(-o "Dir::Etc::SourceList=$work/sources.list" -o "Dir::Etc::SourceParts=/dev/null"
          -o "Dir::State::Lists=$work/lists" -o "Dir::Cache=$work/cache" -o "Debug::NoLocking=1" -o "APT::Sandbox::User=root" -q)
apt-get "${apt_opts[@]}" update >/dev/null
# The interpreter, its standard library and venv, and the C libraries they link, all from trixie.
packages=(python3.13 python3.13-minimal libpython3.13-minimal libpython3.13-stdlib python3.13-venv
          libc6 libgcc-s1 libstdc++6 zlib1g libexpat1 libssl3t64 libffi8 libbz2-1.0 liblzma5 libzstd1
          libsqlite3-0 libmpdec4 libuuid1 libncursesw6 libtinfo6 libreadline8t64 libcrypt1 libgdbm6t64
          libdb5.3t64 libnsl2 libtirpc3t64 libkrb5-3 libk5crypto3 libkrb5support0 libcom-err2 libkeyutils1
          libgssapi-krb5-2 media-types tzdata)
(cd "$work" && apt-get "${apt_opts[@]}" download "${packages[@]}" >/dev/null)
for deb in "$work"/*.deb; do dpkg-deb -x "$deb" "$dest"; done
patchelf=$(command -v patchelf || true)
if [ -z "$patchelf" ]; then
    python3 -m pip install --quiet patchelf
    patchelf=$(command -v patchelf)
fi
"$patchelf" --set-interpreter "$dest/usr/lib/x86_64-linux-gnu/ld-linux-x86-64.so.2" --force-rpath \
    --set-rpath "$dest/usr/lib/x86_64-linux-gnu:$dest/lib/x86_64-linux-gnu" "$python"
"$python" -c "import ssl, sqlite3, ctypes, venv" >&2
echo "$python"
