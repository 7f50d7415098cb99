"""Speech in and out: audio sources, end-pointing, speech-to-text backends and spoken replies.

The mission's LISTEN phase takes audio (a microphone, a WAV file) or text; the
backends turn audio into a transcript behind one interface, chosen in config.
"""
