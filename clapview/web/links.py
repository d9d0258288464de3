"""Signed participant links (`clapview web links`): a study built with `--signed-links` is
opened only through links carrying an HMAC-SHA256 of the participant id under the site's
own key, so no one can take (squat) an id the lab will hand out. The key is made at build,
kept in the site folder under a dotfile's name (`web serve` serves no dotfile) and never
leaves it; the id is signed as the server stores it (values.participant_id)."""

import base64
import hashlib
import hmac
import os
import secrets
from pathlib import Path
from urllib.parse import quote, urlencode

from clapview import values
from clapview.errors import ClapviewError

KEY_FILE = ".clapview-links-key"
SIGNATURE_PARAMETER = "sig"  # the link's query parameter the page sends as `signature`
SIGNATURE_BYTES = 16  # 128 bits of HMAC-SHA256: past guessing, and a short link


def new_key():
    return secrets.token_hex(32) + "\n"


def read_key(site):
    """The site's key (bytes), or None where the site has none."""
    path = Path(site) / KEY_FILE
    try:
        text = path.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as error:
        raise ClapviewError(f"cannot read {path}: {error}") from None
    try:
        return bytes.fromhex(text)
    except ValueError:
        raise ClapviewError(f"{path} is not a key `clapview web build` wrote") from None


def signature(key, participant):
    """The id's signature as a link carries it (URL-safe base64, no padding)."""
    digest = hmac.new(key, values.participant_id(participant).encode(), hashlib.sha256)
    return base64.urlsafe_b64encode(digest.digest()[:SIGNATURE_BYTES]).decode().rstrip("=")


def signed(key, participant, given):
    """Whether `given` is the signature of `participant` under `key`."""
    return isinstance(given, str) and hmac.compare_digest(
        given.encode(), signature(key, participant).encode())


def numbered_ids(count, prefix="P"):
    """P001, P002, ...: `count` ids, numbered to the same width (at least three digits)."""
    width = max(3, len(str(count)))
    return [f"{prefix}{number:0{width}d}" for number in range(1, count + 1)]


def links(site, base_url, participants):
    """[(participant, URL)]: each id's link into the site at `base_url`, signed."""
    key = read_key(site)
    if key is None:
        raise ClapviewError(f"{site} has no link key: build it with `clapview web build "
                            "--signed-links`")
    base = base_url if base_url.endswith("/") else base_url + "/"
    out = []
    for participant in participants:
        try:
            participant = values.participant_id(participant)
        except ValueError as error:
            raise ClapviewError(f"{participant!r}: {error}") from None
        query = urlencode({"participant": participant,
                           SIGNATURE_PARAMETER: signature(key, participant)}, quote_via=quote)
        out.append((participant, f"{base}index.html?{query}"))
    return out


def write_key(path, key_text):
    """The key file, readable by its owner only."""
    with open(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w",
              encoding="ascii") as stream:
        stream.write(key_text)
