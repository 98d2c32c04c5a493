"""Look at recorded episodes: a Viser browser app and USD export."""
