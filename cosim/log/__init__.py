"""The log: the MCAP observer that writes every signal, the bounded record reader, the verified
log reader and recovery, and the in-memory recorder."""
