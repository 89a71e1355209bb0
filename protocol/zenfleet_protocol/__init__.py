"""zenfleet wire protocol: key expressions, messages (codec + validation) and the Zenoh bus helper.

This package imports none of the other zenfleet packages; every process speaks through it.
"""
