"""Training and evaluation entry points for learned explorers (needs the ``train`` extra)."""
