// Connects the npm ads-client to a served target, reads a struct by name, subscribes to a
// counter and prints one JSON line with what it saw. Usage: node ads_client_check.js NETID PORT
"use strict";
const { Client } = require("ads-client");

async function main() {
  const [netId, port] = process.argv.slice(2);
  const client = new Client({
    targetAmsNetId: netId,
    targetAdsPort: 851,
    routerAddress: "127.0.0.1",
    routerTcpPort: Number(port),
    // No local AMS router here: the client speaks to the target directly with its own address.
    localAmsNetId: "127.0.0.1.1.30",
    localAdsPort: 32750,
    timeoutDelay: 15000,  // generous: a loaded machine is slow to answer
    autoReconnect: false,
    hideConsoleWarnings: true,
  });
  const connection = await client.connect();
  const state = await client.readPlcRuntimeState();
  const pose = await client.readValue("GVL_Fx.stPose");
  const counts = [];
  const subscription = await new Promise((resolve, reject) => {
    let sub;
    client
      .subscribeValue("GVL_Fx.nCounter", (data) => {
        // the first three: more may come before the unsubscription is through
        if (counts.length < 3) counts.push(data.value);
        if (counts.length === 3) resolve(sub);
      }, 10, true)
      .then((s) => { sub = s; if (counts.length >= 3) resolve(sub); })
      .catch(reject);
  });
  await subscription.unsubscribe();
  await client.disconnect();
  console.log(JSON.stringify({
    connected: connection.connected,
    adsState: state.adsState,
    pose: pose.value,
    counts,
  }));
}

const timer = setTimeout(() => { console.error("ads-client check timed out"); process.exit(3); }, 50000);
main().then(() => { clearTimeout(timer); }, (err) => {
  console.error(`ads-client check failed: ${err && err.message}`);
  process.exit(1);
});
