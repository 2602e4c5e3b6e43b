version: "3.8"

# The app with its data dir on a named volume. Inside the container it listens on all interfaces;
# the host publishes it on loopback only, so nothing reaches the lab network unless you change that.
services:
  rigcal:
    build: .
    image: rigcal:0.1.0
    environment:
      RIGCAL_DATA_DIR: /data
      RIGCAL_HOST: 0.0.0.0
      RIGCAL_PORT: "8000"
      # RIGCAL_RIG_CONFIG: /config/rig.toml
      # RIGCAL_DATABASE_URL: postgresql+psycopg://rigcal:secret@db:5432/rigcal
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - rigcal-data:/data
    restart: unless-stopped

volumes:
  rigcal-data:
