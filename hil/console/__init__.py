"""The operator console: a local web page that watches and steers a running host
(docs/console.md). The host's end (:mod:`hil.console.link`) is light and never waits; the web
server (:mod:`hil.console.server`) runs in its own process."""
