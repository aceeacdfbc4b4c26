// Mounts Foxglove Studio's App (exported by @foxglove/studio-base's bundle as globals) with:
// - one data source, the "Remote file" one (a log is opened through the app's Open connection
//   dialog, or by ?ds=remote-file&ds.url=... in the page's URL, which the app reads as a deep link);
// - a layout storage holding one layout, the file named by ?layout=..., under the id named by
//   ?layoutId=..., which the app selects (it reads layoutId from the same deep link);
// - an in-memory app configuration: light theme, times in seconds, UTC, no telemetry, no open
//   dialog at start.
// window.studioMounted is set when the App is rendered, window.studioError if mounting failed.
"use strict";

const SETTINGS = {
  colorScheme: "light",
  timezone: "UTC",
  "time.format": "SEC",
  "telemetry.telemetryEnabled": false,
  "telemetry.crashReportingEnabled": false,
  "ui.open-dialog-startup": false,
  "updates.enabled": false,
  hideSignInPrompt: true,
};

class MemoryConfiguration {
  constructor(values) {
    this.values = new Map(Object.entries(values));
    this.listeners = new Map();
  }
  get(key) {
    return this.values.get(key);
  }
  async set(key, value) {
    this.values.set(key, value);
    for (const listener of this.listeners.get(key) ?? []) {
      listener(value);
    }
  }
  addChangeListener(key, listener) {
    if (!this.listeners.has(key)) {
      this.listeners.set(key, new Set());
    }
    this.listeners.get(key).add(listener);
  }
  removeChangeListener(key, listener) {
    this.listeners.get(key)?.delete(listener);
  }
}

// Layouts by id, the same in every namespace: the app only reads ours and writes its edits back.
class MemoryLayouts {
  constructor(layouts) {
    this.layouts = new Map(layouts.map((layout) => [layout.id, layout]));
  }
  async list(_namespace) {
    return [...this.layouts.values()];
  }
  async get(_namespace, id) {
    return this.layouts.get(id);
  }
  async put(_namespace, layout) {
    this.layouts.set(layout.id, layout);
    return layout;
  }
  async delete(_namespace, id) {
    this.layouts.delete(id);
  }
  async importLayouts() {}
}

async function mount() {
  const params = new URL(window.location.href).searchParams;
  const response = await fetch(params.get("layout"));
  if (!response.ok) {
    throw new Error(`layout ${params.get("layout")}: HTTP ${response.status}`);
  }
  const layout = {
    id: params.get("layoutId"),
    name: params.get("layoutId"),
    permission: "CREATOR_WRITE",
    baseline: { data: await response.json(), savedAt: undefined },
    working: undefined,
    syncInfo: undefined,
  };
  // The panels' settings tips ("Open settings to configure ...") would cover the panels: mark
  // them as already seen, for every panel type of the layout.
  const types = Object.keys(layout.baseline.data.configById ?? {}).map((id) => id.split("!")[0]);
  const profile = { onboarding: { settingsTooltipShownForPanelTypes: [...new Set(types)] } };
  localStorage.setItem("studio.profile-data", JSON.stringify(profile));
  await initI18n();
  const app = React.createElement(App, {
    deepLinks: [window.location.href],
    appConfiguration: new MemoryConfiguration(SETTINGS),
    dataSources: [new RemoteDataSourceFactory()],
    layoutStorage: new MemoryLayouts([layout]),
    extensionLoaders: [],
    enableGlobalCss: true,
  });
  ReactDOM.render(app, document.getElementById("root"));
  window.studioMounted = true;
}

mount().catch((error) => {
  window.studioError = String(error);
  console.error(error);
});
