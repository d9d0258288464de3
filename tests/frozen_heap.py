"""Imported last by the fork server that commands under test are forked from
(helpers._PRELOAD): everything it has loaded is moved out of the garbage collector's reach
(gc.freeze), so that a forked command's collections neither walk nor, by touching them,
copy the preloaded heap's pages."""

import gc

gc.freeze()
